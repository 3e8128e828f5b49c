fn main() {
    println!("dtm-retarget");
}
