//! Print the summary of recordings, as `simrun replay FILE.mcap` will.
//!
//! `cargo run --release -p simrun-record --example inspect -- FILE.mcap [FILE.mcap ...]`

fn main() {
    let mut failed = false;
    for arg in std::env::args().skip(1) {
        let t0 = std::time::Instant::now();
        match simrun_record::inspect(std::path::Path::new(&arg)) {
            Ok(s) => {
                print!("{s}");
                println!("(read in {:.0} ms)", t0.elapsed().as_secs_f64() * 1e3);
            }
            Err(e) => {
                eprintln!("error: {e}");
                failed = true;
            }
        }
    }
    std::process::exit(i32::from(failed));
}
