//! Hostile pickles: nesting far deeper than any Python writes, in each of
//! the pickles of a legacy `torch.save` file and in a stored test record,
//! is one clear error naming the file and the byte, never a stack overflow.

#[path = "../../test_support/temp_dir.rs"]
mod temp_dir;
use temp_dir::TempDir;

use dynamics::EnvConfig;
use experiments::{
    AuthorsMethod, ImportedAgent, parse_state_dict, read_state_dict, read_stored_test,
};

/// The deepest nesting the reader accepts (`pickle::MAX_DEPTH`).
const MAX_DEPTH: usize = 1000;

/// How deep the hostile pickles nest: far past what the default 8 MiB
/// stack could drop recursively.
const DEPTH: usize = 300_000;

/// A fresh, empty folder of this test process, named `name`: removed when
/// the test passes.
fn temp_dir(name: &str) -> TempDir {
    TempDir::new(&format!("badinput-pickle-{name}"))
}

/// A protocol 2 pickle of a list nested `depth` levels deep: `depth`
/// empty lists, each appended to the one below.
fn nested_lists(depth: usize) -> Vec<u8> {
    let mut data = b"\x80\x02".to_vec();
    data.extend(std::iter::repeat_n(b']', depth));
    data.extend(std::iter::repeat_n(b'a', depth - 1));
    data.push(b'.');
    data
}

/// The pickles a legacy `torch.save` file starts with, each valid.
const MAGIC: &[u8] = b"\x80\x02\x8a\x0al\xfc\x9cF\xf9 j\xa8P\x19.";
const PROTOCOL: &[u8] = b"\x80\x02M\xe9\x03.";
const SYS_INFO: &[u8] = b"\x80\x02}(X\x0d\x00\x00\x00little_endian\x88u.";

/// The byte at which `nested_lists(DEPTH)` fails: the append that makes
/// level `MAX_DEPTH + 1`.
fn failing_byte(before: usize) -> usize {
    before + 2 + DEPTH + MAX_DEPTH - 1
}

#[test]
fn a_deeply_nested_pickle_in_any_part_of_a_torch_file_is_refused_at_its_byte() {
    let deep = nested_lists(DEPTH);
    let cases: [(&str, Vec<&[u8]>); 4] = [
        ("magic number", vec![]),
        ("protocol version", vec![MAGIC]),
        ("system info", vec![MAGIC, PROTOCOL]),
        ("object", vec![MAGIC, PROTOCOL, SYS_INFO]),
    ];
    for (part, before) in cases {
        let mut bytes = before.concat();
        let offset = failing_byte(bytes.len());
        bytes.extend_from_slice(&deep);
        let err = parse_state_dict(&bytes).unwrap_err();
        assert!(
            err.starts_with(&format!(
                "not a legacy torch.save file: its {part} does not read"
            )),
            "{part}: {err}"
        );
        assert!(
            err.contains(&format!(
                "nesting deeper than {MAX_DEPTH} levels of lists, tuples, dicts or calls at byte {offset}"
            )),
            "{part}: {err}"
        );
    }
    // As a file, the error names it.
    let dir = temp_dir("torch");
    let path = dir.join("deep");
    std::fs::write(&path, &deep).unwrap();
    let err = read_state_dict(&path).unwrap_err().to_string();
    assert!(
        err.starts_with(&format!("{}: not a legacy torch.save file", path.display())),
        "{err}"
    );
    assert!(err.contains("nesting deeper than"), "{err}");
}

#[test]
fn nesting_up_to_the_bound_reads() {
    // A protocol version nested MAX_DEPTH levels deep is read (and refused
    // for what it is, a list, not for its depth).
    let bytes = [MAGIC, &nested_lists(MAX_DEPTH)].concat();
    let err = parse_state_dict(&bytes).unwrap_err();
    assert!(
        err.contains("its protocol version is a list of 1, not the int 1001"),
        "{err}"
    );
}

#[test]
fn an_imported_network_or_stored_test_that_nests_too_deep_names_its_file() {
    let res = temp_dir("res");
    let network = AuthorsMethod::Ppo
        .network_file(&res, 0, Some("swirl"))
        .unwrap();
    std::fs::write(&network, nested_lists(DEPTH)).unwrap();
    let err = ImportedAgent::read(
        &res,
        AuthorsMethod::Ppo,
        0,
        Some("swirl"),
        &EnvConfig::default(),
    )
    .unwrap_err();
    assert!(
        err.starts_with(&format!(
            "{}: not a legacy torch.save file",
            network.display()
        )),
        "{err}"
    );
    assert!(
        err.contains(&format!("nesting deeper than {MAX_DEPTH} levels")),
        "{err}"
    );

    let test = AuthorsMethod::Ppo.test_file(&res, 0, "swirl").unwrap();
    std::fs::write(&test, nested_lists(DEPTH)).unwrap();
    let err = read_stored_test(&test).unwrap_err();
    assert_eq!(
        err,
        format!(
            "{}: pickle byte {}: nesting deeper than {MAX_DEPTH} levels of lists, tuples, dicts or calls",
            test.display(),
            failing_byte(0)
        )
    );
}
