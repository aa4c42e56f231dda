//! Times `read_recording` on a file: `cargo run --release -p carvib-record --example read_bench -- FILE`
fn main() {
    let path = std::path::PathBuf::from(
        std::env::args()
            .nth(1)
            .expect("usage: read_bench FILE.mcap"),
    );
    for _ in 0..3 {
        let t = std::time::Instant::now();
        let bytes = std::fs::read(&path).unwrap();
        let t_io = t.elapsed().as_secs_f64();
        drop(bytes);
        let t = std::time::Instant::now();
        let r = carvib_record::read_recording(&path, None).unwrap();
        let n: usize = r.channels.iter().map(|c| c.values.len()).sum();
        println!(
            "fs::read {t_io:.3} s; read_recording {:.3} s ({} channels, {n} samples)",
            t.elapsed().as_secs_f64(),
            r.channels.len()
        );
    }
}
