fn main() {
    println!("rigscope: in progress");
}
