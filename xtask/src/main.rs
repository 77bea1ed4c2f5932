fn main() {
    let path = std::env::args().nth(1).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    match riccati_core::generate_from_file(&text) {
        Ok(ms) => for m in ms { println!("{}", m.to_file_text(&path)); for (n, o) in &m.stats { eprintln!("{n}: {o}"); } },
        Err(e) => eprintln!("{}", e.render(&path)),
    }
}
