//! rtarm-codegen: customized Newton–Euler code generation (work in progress).
