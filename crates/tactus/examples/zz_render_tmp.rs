fn main() {
    let a: Vec<String> = std::env::args().collect();
    let size = tactus::render_cmd::parse_size(&a[3]).unwrap();
    tactus::render_cmd::render_command(std::path::Path::new(&a[1]), std::path::Path::new(&a[2]), Some(a[4].parse().unwrap()), 30.0, size, a.get(5).cloned()).unwrap();
}
