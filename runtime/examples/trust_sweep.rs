//! Throwaway: open every pack under a folder with the range checks.
fn main() {
    let dir = std::env::args().nth(1).unwrap();
    let (mut ok, mut bad) = (0, 0);
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let p = e.path();
        if p.extension().is_some_and(|x| x == "pack") {
            match shadelab_runtime::pack::PackFile::open(&p) {
                Ok(_) => ok += 1,
                Err(e) => {
                    bad += 1;
                    println!("{e}");
                }
            }
        }
    }
    println!("{ok} opened, {bad} refused");
}
