//! The `valvetol` command: thin; parses arguments and calls the library.

fn main() {
    std::process::exit(valvetol::cli::main());
}
