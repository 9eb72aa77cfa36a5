fn main() {
    // a closed stdout unwinds quietly (what is being written, a bag among
    // them, is still finished by its Drop on the way out) to the exit below
    let default_hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        if !twin::cli::is_broken_pipe(info.payload()) {
            default_hook(info);
        }
    }));
    match std::panic::catch_unwind(twin::cli::main) {
        Ok(code) => std::process::exit(code),
        // stdout closed early (`twin ... | head`): 128 + SIGPIPE, as a shell reports it
        Err(p) if twin::cli::is_broken_pipe(&*p) => std::process::exit(141),
        Err(p) => std::panic::resume_unwind(p),
    }
}
