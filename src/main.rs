fn main() {
    match std::panic::catch_unwind(twin::cli::main) {
        Ok(code) => std::process::exit(code),
        // stdout closed early (`twin ... | head`): 128 + SIGPIPE, as a shell reports it
        Err(p) if twin::cli::is_broken_pipe(&*p) => std::process::exit(141),
        Err(p) => std::panic::resume_unwind(p),
    }
}
