//! The generated code committed in `crates/core/src/customized/` must be
//! what the generator makes from `config/arms/` now.

use std::collections::BTreeSet;

#[test]
fn committed_customized_code_is_up_to_date() {
    let root = rtarm_codegen::workspace_root();
    let files = rtarm_codegen::generate_all(&root).unwrap();
    let mut stale = Vec::new();
    for (path, code) in &files {
        let committed = std::fs::read_to_string(root.join(path)).unwrap_or_default();
        if committed != *code {
            stale.push(path.clone());
        }
    }
    // A file whose arm was removed is stale too.
    let expected: BTreeSet<String> = files.iter().map(|(p, _)| p.clone()).collect();
    for entry in std::fs::read_dir(root.join("crates/core/src/customized")).unwrap() {
        let name = entry.unwrap().file_name().to_string_lossy().into_owned();
        let path = format!("crates/core/src/customized/{name}");
        let handwritten = name == "selected.rs" || name == "structure.rs";
        if name.ends_with(".rs") && !handwritten && !expected.contains(&path) {
            stale.push(format!("{path} (no arm file generates it; delete it)"));
        }
    }
    assert!(
        stale.is_empty(),
        "generated dynamics are stale: {stale:?}\nrun `{}` and commit the result",
        rtarm_codegen::REFRESH_COMMAND
    );
}
