//! rtarm-canopen: the CiA 301/402 subset rtarm speaks (work in progress).
#![no_std]
