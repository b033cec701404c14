fn main() {
    // intel_tex_2 (ISPC kernels) needs the C++ runtime.
    println!("cargo:rustc-link-lib=dylib=stdc++");
}
