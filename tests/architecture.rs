//! The engine never does I/O: `dem` must not import serialisation, bag, ROS
//! or file-system code (architecture.md, habit 1).

#[test]
fn dem_imports_no_io() {
    let forbidden = [
        "serde", "mcap", "ros2", "std::fs", "std::io", "std::net", "toml", "plotters", "println!",
    ];
    let mut stack = vec![std::path::PathBuf::from("src/dem")];
    let mut files = 0;
    while let Some(p) = stack.pop() {
        for e in std::fs::read_dir(&p).unwrap() {
            let path = e.unwrap().path();
            if path.is_dir() {
                stack.push(path);
            } else if path.extension().is_some_and(|x| x == "rs") {
                files += 1;
                let text = std::fs::read_to_string(&path).unwrap();
                for (i, line) in text.lines().enumerate() {
                    let code = line.split("//").next().unwrap();
                    for f in forbidden {
                        assert!(
                            !code.contains(f),
                            "{}:{}: `{f}` in the engine: {line}",
                            path.display(),
                            i + 1
                        );
                    }
                }
            }
        }
    }
    assert!(files > 0);
}
