//! Integration tests of model files: save/load round trips, and every kind of
//! damaged or foreign input refused with an error, never a panic.

use std::collections::HashMap;
use std::fs;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{SystemTime, UNIX_EPOCH};

use safetensors::tensor::{Dtype, SafeTensors, TensorView};
use sapsom_rs::file::model_checksum;
use sapsom_rs::{CartPole, Ending, Error, Goal, Params, PlannerKind, Readout, Result, SapSom};

/// A fresh directory under the system temp dir, removed on drop.
struct TempDir(PathBuf);

impl TempDir {
    fn new(name: &str) -> Self {
        static COUNTER: AtomicU64 = AtomicU64::new(0);
        let nanos = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos());
        let unique = format!(
            "sapsom_rs-test-{name}-{}-{nanos}-{}",
            std::process::id(),
            COUNTER.fetch_add(1, Ordering::Relaxed)
        );
        let path = std::env::temp_dir().join(unique);
        fs::create_dir(&path).expect("create a temporary directory");
        Self(path)
    }

    fn join(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }

    fn file_names(&self) -> Vec<String> {
        let mut names: Vec<String> = fs::read_dir(&self.0)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        names
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = fs::remove_dir_all(&self.0);
    }
}

struct XorShift(u64);

impl XorShift {
    fn next(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        self.0 = x;
        x
    }
}

/// A 6 x 6 map trained on 40 random episodes of the native CartPole.
fn trained_model() -> SapSom {
    let params = Params {
        rows: 6,
        cols: 6,
        seed: 3,
        ..Default::default()
    };
    let mut model = SapSom::new(&params.check().unwrap());
    let mut pole = CartPole::new(11);
    let mut coin = XorShift(0x2545_f491_4f6c_dd1d);
    for episode in 0..40 {
        let mut states = pole.reset(Some(episode)).to_vec();
        let mut actions = Vec::new();
        loop {
            let action = (coin.next() >> 33) as usize & 1;
            let (obs, fell) = pole.step(action).unwrap();
            actions.push(action);
            states.extend_from_slice(&obs);
            if fell {
                break;
            }
        }
        model.train_episode(&states, &actions, true).unwrap();
    }
    model
        .pretrain_episode(&[0.0, 0.1, 0.0, -0.1], 1.5, 0.01)
        .unwrap();
    model
}

fn balance() -> Goal {
    Goal::new(vec![0.0; 4], vec![0.0, 0.0, 1.0, 1.0], true).unwrap()
}

fn sample_states(n: usize) -> Vec<f32> {
    let mut rng = XorShift(0x9e37_79b9_7f4a_7c15);
    let scale = [0.3f32, 0.6, 0.1, 0.9];
    (0..n * 4)
        .map(|i| {
            let unit = (rng.next() >> 40) as f32 / (1u64 << 24) as f32;
            (2.0 * unit - 1.0) * scale[i % 4]
        })
        .collect()
}

fn bits(values: &[f32]) -> Vec<u32> {
    values.iter().map(|v| v.to_bits()).collect()
}

/// The same learned state, and every query answered identically. (`==` itself
/// is checked separately, in `loaded_models_are_equal_under_partial_eq`.)
fn assert_same_model(a: &SapSom, b: &SapSom) {
    assert_eq!(a.params().to_params(), b.params().to_params());
    assert_eq!(a.counters(), b.counters());
    assert_eq!(
        bits(a.som().codebook().as_slice()),
        bits(b.som().codebook().as_slice())
    );
    assert_eq!(
        bits(&a.transitions().to_row_major()),
        bits(&b.transitions().to_row_major())
    );
    assert_eq!(a.next_units(), b.next_units());
    assert_eq!(a.readout_stats(), b.readout_stats());
    let states = sample_states(200);
    let goal = balance();
    let raw = Goal::new(vec![0.0, 0.0, 0.1, 0.0], vec![0.0, 0.0, 1.0, 1.0], false).unwrap();
    for g in [&goal, &raw] {
        for horizon in [1, 3] {
            assert_eq!(
                a.act_batch(&states, g, horizon).unwrap(),
                b.act_batch(&states, g, horizon).unwrap()
            );
        }
    }
    for u in states.chunks(4).take(40) {
        for readout in Readout::ALL {
            let pa = a.predict(u, &[0, 1, 1, 0], readout).unwrap();
            let pb = b.predict(u, &[0, 1, 1, 0], readout).unwrap();
            assert_eq!(bits(&pa), bits(&pb));
        }
        assert_eq!(
            a.plan(u, &goal, 4).unwrap().0,
            b.plan(u, &goal, 4).unwrap().0
        );
    }
    let control = |m: &SapSom| {
        m.control_cartpole(
            &goal,
            &[1, 2, 3, 4],
            None,
            PlannerKind::search(1),
            Readout::Mode,
            100,
        )
        .unwrap()
        .actions
    };
    assert_eq!(control(a), control(b));
}

/// Runs `call`, failing the test if it panics; returns its result.
fn no_panic<T>(what: &str, call: impl FnOnce() -> Result<T>) -> Result<T> {
    match catch_unwind(AssertUnwindSafe(call)) {
        Ok(result) => result,
        Err(_) => panic!("{what}: panicked instead of returning an error"),
    }
}

fn assert_format_error(what: &str, bytes: &[u8]) {
    match no_panic(what, || SapSom::from_bytes(bytes)) {
        Err(Error::Format(message)) => assert!(!message.is_empty(), "{what}: empty message"),
        Err(other) => panic!("{what}: expected Error::Format, got {other:?}"),
        Ok(_) => panic!("{what}: accepted"),
    }
}

/// Loading `bytes` from a file must fail with Error::Format (or Error::Io).
fn assert_file_refused(dir: &TempDir, what: &str, bytes: &[u8]) {
    let path = dir.join("refused.safetensors");
    fs::write(&path, bytes).unwrap();
    match no_panic(what, || SapSom::load(&path)) {
        Err(Error::Format(message)) => assert!(
            message.contains(&*path.to_string_lossy()),
            "{what}: the message {message:?} does not name the file"
        ),
        Err(Error::Io { .. }) => {}
        Err(other) => panic!("{what}: expected Error::Format, got {other:?}"),
        Ok(_) => panic!("{what}: accepted"),
    }
}

/// A tensor as (name, dtype, shape, little-endian data).
type Tensor = (String, Dtype, Vec<usize>, Vec<u8>);
/// A change to the tensors of a model file.
type Change = fn(Vec<Tensor>) -> Vec<Tensor>;

/// The length of the JSON header (the first 8 bytes, little-endian).
fn header_len(bytes: &[u8]) -> usize {
    u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize
}

/// The model's file with its metadata edited by `edit` and its tensors as given
/// by `tensors` (name, dtype, shape, data), re-serialized with safetensors,
/// with its checksum made right again (unless `edit` removed it).
fn rewrite(
    bytes: &[u8],
    edit: impl FnOnce(&mut HashMap<String, String>),
    tensors: impl FnOnce(Vec<Tensor>) -> Vec<Tensor>,
) -> Vec<u8> {
    let (_, header) = SafeTensors::read_metadata(bytes).unwrap();
    let mut meta = header
        .metadata()
        .clone()
        .expect("model files carry metadata");
    edit(&mut meta);
    let file = SafeTensors::deserialize(bytes).unwrap();
    let original = file
        .tensors()
        .into_iter()
        .map(|(name, view)| {
            (
                name,
                view.dtype(),
                view.shape().to_vec(),
                view.data().to_vec(),
            )
        })
        .collect();
    let owned = tensors(original);
    let views = || -> Vec<(String, TensorView<'_>)> {
        owned
            .iter()
            .map(|(name, dtype, shape, data)| {
                (
                    name.clone(),
                    TensorView::new(*dtype, shape.clone(), data).unwrap(),
                )
            })
            .collect()
    };
    let first = safetensors::serialize(views(), Some(meta.clone())).unwrap();
    if !meta.contains_key("checksum") {
        return first;
    }
    let data = &first[8 + header_len(&first)..];
    let sum = model_checksum(meta.iter().map(|(k, v)| (k.as_str(), v.as_str())), data);
    meta.insert("checksum".into(), format!("{sum:016x}"));
    safetensors::serialize(views(), Some(meta)).unwrap()
}

fn with_metadata(bytes: &[u8], edit: impl FnOnce(&mut HashMap<String, String>)) -> Vec<u8> {
    rewrite(bytes, edit, |t| t)
}

// -- round trips ---------------------------------------------------------------

#[test]
fn save_and_load_round_trip() {
    let dir = TempDir::new("round-trip");
    let model = trained_model();
    let path = dir.join("model.safetensors");
    model.save(&path).unwrap();
    let loaded = SapSom::load(&path).unwrap();
    assert_same_model(&model, &loaded);
    assert_eq!(loaded.counters().episodes_trained, 40);
    assert_eq!(loaded.counters().episodes_pretrained, 1);
    assert!(!loaded.episode_open());
    // No temporary file is left beside it.
    assert_eq!(dir.file_names(), ["model.safetensors"]);
    // The loaded model trains on exactly like the original.
    let (mut a, mut b) = (model.clone(), loaded);
    let states = sample_states(6);
    a.train_episode(&states, &[0, 1, 1, 0, 1], true).unwrap();
    b.train_episode(&states, &[0, 1, 1, 0, 1], true).unwrap();
    assert_same_model(&a, &b);
}

#[test]
fn bytes_round_trip_and_unusual_hyperparameters() {
    let model = trained_model();
    assert_same_model(&model, &SapSom::from_bytes(&model.to_bytes()).unwrap());
    let odd = Params {
        rows: 3,
        cols: 5,
        dim: 2,
        n_actions: 3,
        seed: u64::MAX,
        sigma0: Some(0.7),
        sigma_min: 0.3,
        som_learning_rate: 0.123,
        transition_learning_rate: 1.0,
        support_threshold: 0.0,
        recognition_weights: None,
        readout_ridge: 0.25,
        learn_readouts: true,
        learn_termination: false,
        action_values: Some(vec![-1.0, 0.0, 2.5]),
    }
    .check()
    .unwrap();
    let mut odd = SapSom::new(&odd);
    odd.train_episode(&[0.0, 1.0, 0.5, 0.2, 0.1, 0.1], &[2, 1], true)
        .unwrap();
    let loaded = SapSom::from_bytes(&odd.to_bytes()).unwrap();
    assert!(
        loaded == odd,
        "explicit sigma0: the loaded model is not == the saved one"
    );
    assert_eq!(loaded.params().seed(), u64::MAX);
    assert_eq!(loaded.params().som_learning_rate(), 0.123);
    assert_eq!(loaded.params().to_params(), odd.params().to_params());
}

#[test]
fn loaded_models_are_equal_under_partial_eq() {
    // `SapSom: PartialEq` compares the learned state, so a loaded model must be `==`
    // the saved one, whether sigma0 was given or left to its default.
    let dir = TempDir::new("eq");
    let path = dir.join("model.safetensors");
    let trained = trained_model();
    let explicit = SapSom::new(
        &Params {
            rows: 4,
            cols: 4,
            sigma0: Some(1.0),
            ..Default::default()
        }
        .check()
        .unwrap(),
    );
    let defaulted = SapSom::new(
        &Params {
            rows: 4,
            cols: 4,
            ..Default::default()
        }
        .check()
        .unwrap(),
    );
    assert_eq!(
        explicit.params().sigma0(),
        defaulted.params().sigma0(),
        "both resolve sigma0 = 0.25 * 4"
    );
    let mut failures = Vec::new();
    for (what, model) in [
        ("trained, default sigma0", &trained),
        ("explicit sigma0", &explicit),
        ("default sigma0", &defaulted),
    ] {
        if SapSom::from_bytes(&model.to_bytes()).unwrap() != *model {
            failures.push(format!("{what}: from_bytes(to_bytes(m)) != m"));
        }
        model.save(&path).unwrap();
        let loaded = SapSom::load(&path).unwrap();
        if loaded != *model {
            failures.push(format!(
                "{what}: load(save(m)) != m; params {:?} vs {:?}",
                model.params(),
                loaded.params()
            ));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn saving_over_a_file_replaces_it() {
    let dir = TempDir::new("replace");
    let path = dir.join("model.safetensors");
    fs::write(&path, b"an old file that is not a model").unwrap();
    let small = SapSom::new(
        &Params {
            rows: 2,
            cols: 3,
            ..Default::default()
        }
        .check()
        .unwrap(),
    );
    small.save(&path).unwrap();
    assert_same_model(&small, &SapSom::load(&path).unwrap());
    let model = trained_model();
    model.save(&path).unwrap();
    assert_same_model(&model, &SapSom::load(&path).unwrap());
    assert_eq!(dir.file_names(), ["model.safetensors"]);
}

#[test]
fn the_rewrite_helper_itself_keeps_a_valid_model() {
    // Guards the tests below: an unchanged rewrite loads as the same model.
    let model = trained_model();
    let same = with_metadata(&model.to_bytes(), |_| {});
    assert_same_model(&model, &SapSom::from_bytes(&same).unwrap());
}

// -- refused input ---------------------------------------------------------------

#[test]
fn one_changed_byte_in_any_tensor_or_the_metadata_fails_the_checksum() {
    let dir = TempDir::new("checksum");
    let model = trained_model();
    let bytes = model.to_bytes();
    let start = 8 + header_len(&bytes);
    let file = SafeTensors::deserialize(&bytes).unwrap();
    let mut changed = Vec::new();
    for (name, view) in file.tensors() {
        // The middle byte of the tensor's data: another finite value for f32.
        let offset = view.data().as_ptr() as usize - bytes.as_ptr() as usize;
        let at = offset + view.data().len() / 2 / 4 * 4;
        let mut b = bytes.clone();
        b[at] ^= 1;
        changed.push((name, b));
    }
    assert!(
        changed.len() >= 2,
        "the codebook and the transitions at least"
    );
    // One byte of the metadata: a digit of the seed (still a valid seed).
    let header = std::str::from_utf8(&bytes[8..start]).unwrap();
    let seed = header.find("\"seed\":\"").unwrap() + "\"seed\":\"".len();
    let mut b = bytes.clone();
    b[8 + seed] = if b[8 + seed] == b'3' { b'4' } else { b'3' };
    changed.push(("metadata".into(), b));
    for (what, b) in &changed {
        let path = dir.join("damaged.safetensors");
        fs::write(&path, b).unwrap();
        match SapSom::load(&path) {
            Err(Error::Format(message)) => {
                assert!(
                    message.contains(&*path.to_string_lossy()),
                    "{what}: {message}"
                );
                assert!(message.contains("checksum"), "{what}: {message}");
            }
            other => panic!("{what}: expected the checksum to fail, got {other:?}"),
        }
    }
    // A file without a checksum (written before it existed) still loads.
    let older = with_metadata(&bytes, |m| {
        m.remove("checksum").expect("written with a checksum");
    });
    assert_same_model(&model, &SapSom::from_bytes(&older).unwrap());
}

#[test]
fn missing_files_and_directories_are_io_errors() {
    let dir = TempDir::new("io");
    let missing = dir.join("missing.safetensors");
    match SapSom::load(&missing) {
        Err(Error::Io { path, source }) => {
            assert_eq!(path, missing);
            assert_eq!(source.kind(), std::io::ErrorKind::NotFound);
        }
        other => panic!("expected Error::Io, got {other:?}"),
    }
    // A directory is not a model file.
    assert!(matches!(
        no_panic("load a directory", || SapSom::load(&dir.0)),
        Err(Error::Io { .. } | Error::Format(_))
    ));
    // Saving into a directory that does not exist.
    let model = trained_model();
    let nowhere = dir.join("no/such/dir/model.safetensors");
    assert!(matches!(model.save(&nowhere), Err(Error::Io { .. })));
    // Saving to a path that names no file.
    assert!(matches!(
        no_panic("save to /", || model.save(Path::new("/"))),
        Err(Error::Io { .. })
    ));
    assert!(dir.file_names().is_empty());
}

#[test]
fn truncated_bytes_are_refused() {
    let dir = TempDir::new("truncated");
    let bytes = trained_model().to_bytes();
    let header_end = 8 + header_len(&bytes);
    let cuts = [
        0,
        1,
        7,
        8,
        9,
        header_end / 2,
        header_end - 1,
        header_end,
        header_end + 1,
        bytes.len() / 2,
        bytes.len() - 4,
        bytes.len() - 1,
    ];
    for cut in cuts {
        assert_format_error(&format!("cut at {cut}"), &bytes[..cut]);
        assert_file_refused(&dir, &format!("file cut at {cut}"), &bytes[..cut]);
    }
    // Trailing garbage is refused too: the sizes are checked against the header.
    let mut longer = bytes.clone();
    longer.extend_from_slice(&[0; 4]);
    assert_format_error("4 extra bytes", &longer);
}

#[test]
fn a_flipped_header_byte_is_refused() {
    let bytes = trained_model().to_bytes();
    let header_end = 8 + header_len(&bytes);
    for i in 0..header_end {
        let mut flipped = bytes.clone();
        flipped[i] ^= 0xff;
        assert_format_error(&format!("byte {i} flipped"), &flipped);
    }
}

#[test]
fn single_bit_flips_never_panic() {
    // A one-bit change may still be a valid model (a seed digit, a codebook value);
    // it must then load as a usable model, and otherwise be refused.
    let bytes = trained_model().to_bytes();
    let goal = balance();
    let mut accepted = 0;
    let positions = (0..bytes.len()).step_by(7).chain(0..64);
    for i in positions {
        for bit in [0, 3, 6] {
            let mut flipped = bytes.clone();
            flipped[i] ^= 1 << bit;
            match no_panic(&format!("bit {bit} of byte {i}"), || {
                SapSom::from_bytes(&flipped)
            }) {
                Ok(model) => {
                    accepted += 1;
                    let u = [0.01, 0.0, -0.02, 0.1];
                    let action = no_panic("act on the loaded model", || model.act(&u, &goal, 2));
                    assert!(action.unwrap() < 2);
                }
                Err(Error::Format(_)) => {}
                Err(other) => panic!("bit {bit} of byte {i}: unexpected {other:?}"),
            }
        }
    }
    assert!(accepted > 0, "flips in the tensor data keep a valid file");
}

#[test]
fn empty_and_random_files_are_refused() {
    let dir = TempDir::new("random");
    assert_format_error("empty bytes", &[]);
    assert_file_refused(&dir, "empty file", &[]);
    let mut rng = XorShift(0x1234_5678_9abc_def1);
    for len in [1usize, 8, 16, 100, 4096, 65536] {
        let random: Vec<u8> = (0..len).map(|_| rng.next() as u8).collect();
        assert_format_error(&format!("{len} random bytes"), &random);
        assert_file_refused(&dir, &format!("file of {len} random bytes"), &random);
        // Random bytes behind a plausible header length.
        let mut framed = ((len as u64).saturating_sub(8)).to_le_bytes().to_vec();
        framed.extend_from_slice(&random[..len.saturating_sub(8)]);
        assert_format_error(&format!("{len} framed random bytes"), &framed);
    }
    // A header that claims far more bytes than there are.
    let mut huge = u64::MAX.to_le_bytes().to_vec();
    huge.extend_from_slice(b"{}");
    assert_format_error("header length u64::MAX", &huge);
    // Valid JSON, but no sapsom_rs model.
    let mut empty_json = 2u64.to_le_bytes().to_vec();
    empty_json.extend_from_slice(b"{}");
    assert_format_error("empty safetensors", &empty_json);
}

#[test]
fn a_newer_format_version_is_refused() {
    let bytes = trained_model().to_bytes();
    let newer = with_metadata(&bytes, |meta| {
        assert_eq!(meta.get("format_version").map(String::as_str), Some("3"));
        meta.insert("format_version".into(), "6".into());
    });
    match no_panic("format_version 6", || SapSom::from_bytes(&newer)) {
        Err(Error::Format(message)) => assert!(
            message.contains("version 6"),
            "the message {message:?} should name the version"
        ),
        other => panic!("format_version 6: expected Error::Format, got {other:?}"),
    }
    let dir = TempDir::new("version");
    assert_file_refused(&dir, "file of format_version 6", &newer);
}

fn weighted_model() -> SapSom {
    let params = Params {
        rows: 4,
        cols: 4,
        recognition_weights: Some(vec![0.0, 0.1, 1.0, 0.7]),
        ..Default::default()
    };
    let mut model = SapSom::new(&params.check().unwrap());
    let states = [
        0.0, 0.0, 0.01, 0.0, 0.3, -0.2, 0.02, 0.3, 0.5, 0.1, 0.0, -0.2,
    ];
    // Without transition learning no readout learns: a version-2 model.
    model.train_episode(&states, &[1, 0], false).unwrap();
    model
}

fn format_version(bytes: &[u8]) -> Option<String> {
    let mut version = None;
    with_metadata(bytes, |meta| version = meta.get("format_version").cloned());
    version
}

#[test]
fn recognition_weights_need_version_2_and_round_trip() {
    let model = weighted_model();
    let bytes = model.to_bytes();
    let loaded = SapSom::from_bytes(&bytes).unwrap();
    assert_same_model(&model, &loaded);
    assert_eq!(
        loaded.params().recognition_weights(),
        Some(&[0.0, 0.1, 1.0, 0.7][..])
    );
    let u = [5.0, 0.0, 0.01, 0.0];
    assert_eq!(loaded.winner(&u).unwrap(), model.winner(&u).unwrap());
    assert_eq!(format_version(&bytes).as_deref(), Some("2"));
    let paper = SapSom::new(&Params::default().check().unwrap());
    assert_eq!(format_version(&paper.to_bytes()).as_deref(), Some("1"));
    let as_version_1 = with_metadata(&bytes, |meta| {
        meta.insert("format_version".into(), "1".into());
    });
    assert_format_error("version 1 with recognition_weights", &as_version_1);
    for bad in ["0,0.1,1", "0,0.1,x,1", "0,-1,1,1", ""] {
        let edited = with_metadata(&bytes, |meta| {
            meta.insert("recognition_weights".into(), bad.into());
        });
        assert_format_error(&format!("recognition_weights {bad:?}"), &edited);
    }
}

#[test]
fn foreign_or_inconsistent_metadata_is_refused() {
    let bytes = trained_model().to_bytes();
    type Edit = fn(&mut HashMap<String, String>);
    let edits: [(&str, Edit); 14] = [
        ("format_version 0", |m| {
            m.insert("format_version".into(), "0".into());
        }),
        ("format_version text", |m| {
            m.insert("format_version".into(), "one".into());
        }),
        ("no format_version", |m| {
            m.remove("format_version");
        }),
        ("format other", |m| {
            m.insert("format".into(), "other".into());
        }),
        ("no format", |m| {
            m.remove("format");
        }),
        ("no metadata keys", |m| m.clear()),
        ("rows 7 (tensor shapes disagree)", |m| {
            m.insert("rows".into(), "7".into());
        }),
        ("dim 5", |m| {
            m.insert("dim".into(), "5".into());
        }),
        ("n_actions 3", |m| {
            m.insert("n_actions".into(), "3".into());
        }),
        ("rows 0", |m| {
            m.insert("rows".into(), "0".into());
        }),
        ("sigma0 NaN", |m| {
            m.insert("sigma0".into(), "NaN".into());
        }),
        ("som_learning_rate 2", |m| {
            m.insert("som_learning_rate".into(), "2".into());
        }),
        ("negative counter", |m| {
            m.insert("steps_trained".into(), "-1".into());
        }),
        ("no seed", |m| {
            m.remove("seed");
        }),
    ];
    for (what, edit) in edits {
        assert_format_error(what, &with_metadata(&bytes, edit));
    }
}

#[test]
fn foreign_or_damaged_tensors_are_refused() {
    let bytes = trained_model().to_bytes();
    let cases: [(&str, Change); 7] = [
        ("codebook missing", |t| {
            t.into_iter().filter(|x| x.0 != "codebook").collect()
        }),
        ("an extra tensor", |mut t| {
            t.push(("extra".into(), Dtype::F32, vec![1], vec![0; 4]));
            t
        }),
        ("transitions as F64", |t| {
            t.into_iter()
                .map(|(name, dtype, mut shape, data)| {
                    if name == "transitions" {
                        shape[2] /= 2;
                        (name, Dtype::F64, shape, data)
                    } else {
                        (name, dtype, shape, data)
                    }
                })
                .collect()
        }),
        ("codebook transposed", |t| {
            t.into_iter()
                .map(|(name, dtype, mut shape, data)| {
                    if name == "codebook" {
                        shape.reverse();
                    }
                    (name, dtype, shape, data)
                })
                .collect()
        }),
        ("codebook flattened", |t| {
            t.into_iter()
                .map(|(name, dtype, shape, data)| {
                    if name == "codebook" {
                        (name, dtype, vec![shape.iter().product()], data)
                    } else {
                        (name, dtype, shape, data)
                    }
                })
                .collect()
        }),
        ("NaN in the codebook", |t| {
            t.into_iter()
                .map(|(name, dtype, shape, mut data)| {
                    if name == "codebook" {
                        data[8..12].copy_from_slice(&f32::NAN.to_le_bytes());
                    }
                    (name, dtype, shape, data)
                })
                .collect()
        }),
        ("infinity in the transitions", |t| {
            t.into_iter()
                .map(|(name, dtype, shape, mut data)| {
                    if name == "transitions" {
                        let at = data.len() - 4;
                        data[at..].copy_from_slice(&f32::INFINITY.to_le_bytes());
                    }
                    (name, dtype, shape, data)
                })
                .collect()
        }),
    ];
    for (what, change) in cases {
        assert_format_error(what, &rewrite(&bytes, |_| {}, change));
    }
}

/// `name`'s data edited by `edit` (other tensors as they are).
fn edit_tensor(bytes: &[u8], name: &'static str, edit: fn(Tensor) -> Tensor) -> Vec<u8> {
    rewrite(
        bytes,
        |_| {},
        |t| {
            t.into_iter()
                .map(|x| if x.0 == name { edit(x) } else { x })
                .collect()
        },
    )
}

#[test]
fn readouts_need_version_3_and_round_trip() {
    let model = trained_model();
    let bytes = model.to_bytes();
    assert_eq!(format_version(&bytes).as_deref(), Some("3"));
    assert!(!model.readout_stats().unwrap().is_empty());
    let loaded = SapSom::from_bytes(&bytes).unwrap();
    assert_same_model(&model, &loaded);
    assert_eq!(loaded, model);
    // A non-default ridge alone needs version 3 too.
    let ridged = Params {
        rows: 3,
        cols: 3,
        readout_ridge: 0.5,
        ..Default::default()
    };
    let ridged = SapSom::new(&ridged.check().unwrap());
    let ridged_bytes = ridged.to_bytes();
    assert_eq!(format_version(&ridged_bytes).as_deref(), Some("3"));
    assert_eq!(
        SapSom::from_bytes(&ridged_bytes)
            .unwrap()
            .params()
            .readout_ridge(),
        0.5
    );

    let as_version_2 = with_metadata(&bytes, |meta| {
        meta.insert("format_version".into(), "2".into());
    });
    assert_format_error("version 2 with readout tensors", &as_version_2);
    let v1 = SapSom::new(&Params::default().check().unwrap()).to_bytes();
    let ridge_in_v1 = with_metadata(&v1, |meta| {
        meta.insert("readout_ridge".into(), "0.1".into());
    });
    assert_format_error("version 1 with readout_ridge", &ridge_in_v1);
    let bad_ridge = with_metadata(&bytes, |meta| {
        meta.insert("readout_ridge".into(), "-1".into());
    });
    assert_format_error("negative readout_ridge", &bad_ridge);
    let missing = rewrite(
        &bytes,
        |_| {},
        |t| t.into_iter().filter(|x| x.0 != "readout_weight").collect(),
    );
    assert_format_error("readout_weight missing", &missing);
    type Case = (&'static str, &'static str, fn(Tensor) -> Tensor);
    let cases: [Case; 4] = [
        ("a negative readout weight", "readout_weight", |mut x| {
            x.3[..8].copy_from_slice(&(-1.0f64).to_le_bytes());
            x
        }),
        (
            "NaN in a readout scatter",
            "readout_cross_scatter",
            |mut x| {
                x.3[8..16].copy_from_slice(&f64::NAN.to_le_bytes());
                x
            },
        ),
        (
            "readout means as F32",
            "readout_mean_state",
            |(n, _, mut shape, d)| {
                shape[2] *= 2;
                (n, Dtype::F32, shape, d)
            },
        ),
        (
            "readout means of the wrong shape",
            "readout_mean_displacement",
            |(n, t, mut shape, d)| {
                shape.swap(0, 2);
                (n, t, shape, d)
            },
        ),
    ];
    for (what, name, edit) in cases {
        assert_format_error(what, &edit_tensor(&bytes, name, edit));
    }
    let dir = TempDir::new("readouts");
    assert_file_refused(&dir, "version 2 with readout tensors", &as_version_2);
}

#[test]
fn earlier_versions_load_without_readouts() {
    // A version-2 file (written before readouts existed: no readout data)
    // loads as a model that has learned none, predicting no motion.
    let model = weighted_model();
    let loaded = SapSom::from_bytes(&model.to_bytes()).unwrap();
    assert!(loaded.readout_stats().unwrap().is_empty());
    let u = [0.1, -0.2, 0.03, 0.4];
    for readout in [Readout::Displacement, Readout::LocalLinearDensity] {
        assert_eq!(
            loaded.predict(&u, &[0, 1], readout).unwrap(),
            [u, u].concat()
        );
    }
}

#[test]
fn a_model_without_readouts_round_trips_without_their_tensors() {
    let params = Params {
        rows: 4,
        cols: 4,
        learn_readouts: false,
        ..Default::default()
    };
    let mut model = SapSom::new(&params.check().unwrap());
    let states = [
        0.0, 0.0, 0.01, 0.0, 0.3, -0.2, 0.02, 0.3, 0.5, 0.1, 0.0, -0.2,
    ];
    model.train_episode(&states, &[1, 0], true).unwrap();
    assert!(model.readout_stats().is_none());
    let err = model
        .predict(&states[..4], &[0], Readout::LocalLinear)
        .unwrap_err()
        .to_string();
    assert!(err.contains("learn_readouts"), "{err}");
    let bytes = model.to_bytes();
    assert_eq!(format_version(&bytes).as_deref(), Some("3"));
    let loaded = SapSom::from_bytes(&bytes).unwrap();
    assert_eq!(loaded, model);
    assert!(!loaded.params().learn_readouts());
    for bad in ["yes", ""] {
        let edited = with_metadata(&bytes, |meta| {
            meta.insert("learn_readouts".into(), bad.into());
        });
        assert_format_error(&format!("learn_readouts {bad:?}"), &edited);
    }
    // Claiming readouts without their tensors is refused.
    let claimed = with_metadata(&bytes, |meta| {
        meta.insert("learn_readouts".into(), "true".into());
    });
    assert_format_error("learn_readouts without the tensors", &claimed);
}

#[test]
fn a_model_that_learns_where_episodes_end_round_trips_as_version_4() {
    let params = Params {
        rows: 4,
        cols: 4,
        learn_termination: true,
        ..Default::default()
    };
    let mut model = SapSom::new(&params.check().unwrap());
    let states = [
        0.0, 0.0, 0.01, 0.0, 0.3, -0.2, 0.02, 0.3, 0.5, 0.1, 0.2, -0.2,
    ];
    model
        .train_episode_to(&states, &[1, 0], true, Ending::Terminated)
        .unwrap();
    let tau = model.ends().expect("learned").tau().to_vec();
    assert!(tau.iter().any(|&t| t > 0.0), "{tau:?}");
    let bytes = model.to_bytes();
    assert_eq!(format_version(&bytes).as_deref(), Some("4"));
    let loaded = SapSom::from_bytes(&bytes).unwrap();
    assert_eq!(loaded, model);
    assert_eq!(bits(loaded.ends().unwrap().tau()), bits(&tau));
    assert_same_model(&loaded, &model);
    // A model without ends still writes an earlier version.
    let mut plain = SapSom::new(
        &Params {
            rows: 4,
            cols: 4,
            ..Default::default()
        }
        .check()
        .unwrap(),
    );
    plain.train_episode(&states, &[1, 0], true).unwrap();
    assert_eq!(format_version(&plain.to_bytes()).as_deref(), Some("3"));
    for bad in ["yes", ""] {
        let edited = with_metadata(&bytes, |meta| {
            meta.insert("learn_termination".into(), bad.into());
        });
        assert_format_error(&format!("learn_termination {bad:?}"), &edited);
    }
    let older = with_metadata(&bytes, |meta| {
        meta.insert("format_version".into(), "3".into());
    });
    assert_format_error("learn_termination in version 3", &older);
    let without = rewrite(
        &bytes,
        |_| {},
        |t| t.into_iter().filter(|x| x.0 != "ends").collect(),
    );
    assert_format_error("learn_termination without the ends tensor", &without);
    let out_of_range = rewrite(
        &bytes,
        |_| {},
        |t| {
            t.into_iter()
                .map(|(name, dtype, shape, data)| {
                    if name == "ends" {
                        let data = std::iter::repeat_n(1.5f32.to_le_bytes(), shape[0])
                            .flatten()
                            .collect();
                        (name, dtype, shape, data)
                    } else {
                        (name, dtype, shape, data)
                    }
                })
                .collect()
        },
    );
    assert_format_error("ends outside [0, 1]", &out_of_range);
}
