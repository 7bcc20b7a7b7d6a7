//! The winner search against the scalar reference, and the artifact reader
//! against every kind of damage.

mod common;

use common::{Buffer, Coin, Random};
use sapsom_infer::{Error, Policy, format, kernels};

#[test]
fn winner_is_the_first_minimum_of_the_reference() {
    let mut coin = Coin(7);
    let mut scratch = vec![0.0f32; 64 * 64];
    for (rows, cols) in [
        (1, 1),
        (1, 2),
        (1, 7),
        (2, 4),
        (3, 5),
        (8, 8),
        (9, 9),
        (16, 16),
        (5, 27),
        (32, 32),
    ] {
        for dim in [1, 2, 4, 7] {
            for weighted in [false, true] {
                let p = Random::new(&mut coin, rows, cols, dim, weighted);
                let n = rows * cols;
                for trial in 0..200 {
                    let scale = if trial % 50 == 49 { 1e30 } else { 1.5 };
                    let u: Vec<f32> = (0..dim).map(|_| coin.uniform() * scale).collect();
                    let w = p.weights.as_deref();
                    let expect = kernels::winner_reference(&p.codebook, n, w, &u, &mut scratch);
                    assert_eq!(
                        kernels::winner(&p.codebook, n, w, &u),
                        expect,
                        "{rows}x{cols} dim {dim} weighted {weighted} u {u:?}"
                    );
                }
            }
        }
    }
}

#[test]
fn ties_go_to_the_lowest_unit_in_every_block() {
    // 150 units, all the same but units 70 and 140, which are nearer: 70 wins.
    let n = 150;
    let mut codebook = vec![1.0f32; n];
    codebook[70] = 0.5;
    codebook[140] = 0.5;
    assert_eq!(kernels::winner(&codebook, n, None, &[0.0]), 70);
    // All equal: unit 0.
    assert_eq!(kernels::winner(&vec![2.0; n], n, None, &[0.0]), 0);
    // Squares overflow f32 everywhere: the f64 path picks the nearest.
    let far: Vec<f32> = (0..n).map(|j| j as f32 * 1e36).collect();
    assert_eq!(kernels::winner(&far, n, None, &[3.0e38]), n - 1);
    assert_eq!(kernels::winner(&far, n, None, &[-3.0e38]), 0);
    assert_eq!(kernels::argmin::<f32>(&[]), 0);
    assert_eq!(
        kernels::argmin(&[3.0, 1.0, 2.0, 1.0, 5.0, 6.0, 7.0, 8.0, 1.0, 0.5, 0.5]),
        9
    );
}

#[test]
fn squared_distances_are_the_formula() {
    let mut coin = Coin(11);
    let p = Random::new(&mut coin, 3, 7, 3, true);
    let n = 21;
    let u = [0.3f32, -0.2, 0.9];
    let mut out = vec![0.0; n];
    kernels::squared_distances(&p.codebook, n, p.weights.as_deref(), &u, &mut out);
    let w = p.weights.as_ref().unwrap();
    for (j, &d) in out.iter().enumerate() {
        let mut e = 0.0f32;
        for i in 0..3 {
            if w[i] != 0.0 {
                let x = u[i] - p.codebook[i * n + j];
                e += w[i] * (x * x);
            }
        }
        assert_eq!(d, e, "unit {j}");
        let exact = kernels::squared_distance_f64(&p.codebook, n, Some(w), &u, j);
        assert!((exact - f64::from(e)).abs() < 1e-5);
    }
}

#[test]
fn decisions_read_the_table_at_the_winner() {
    let mut coin = Coin(3);
    let mut scratch = vec![0.0f32; 1024];
    for weighted in [false, true] {
        let p = Random::new(&mut coin, 16, 16, 4, weighted);
        let buffer = p.encode("value");
        let policy = Policy::from_bytes(buffer.bytes()).unwrap();
        assert_eq!(
            (policy.rows(), policy.cols(), policy.n_units(), policy.dim()),
            (16, 16, 256, 4)
        );
        assert_eq!(
            (policy.n_actions(), policy.planner()),
            (p.n_actions, "value")
        );
        assert_eq!(policy.codebook(), &p.codebook[..]);
        assert_eq!(policy.weights(), p.weights.as_deref());
        assert_eq!(policy.table(), &p.table[..]);
        for _ in 0..1000 {
            let u: Vec<f32> = (0..4).map(|_| coin.uniform()).collect();
            let unit =
                kernels::winner_reference(&p.codebook, 256, p.weights.as_deref(), &u, &mut scratch);
            assert_eq!(policy.winner(&u).unwrap(), unit);
            assert_eq!(policy.decide(&u).unwrap(), usize::from(p.table[unit]));
        }
        assert_eq!(
            policy.decide(&[0.0; 3]),
            Err(Error::WrongDimension {
                expected: 4,
                got: 3
            })
        );
        assert_eq!(
            policy.decide(&[0.0, f32::NAN, 0.0, 0.0]),
            Err(Error::NonFiniteState)
        );
        assert_eq!(
            policy.decide(&[0.0, 0.0, f32::INFINITY, 0.0]),
            Err(Error::NonFiniteState)
        );
    }
}

/// Sets the u32 at `at` and makes the checksum right again.
fn patched(bytes: &[u8], at: usize, value: &[u8]) -> Buffer {
    let mut b = Buffer::from_bytes(bytes);
    b.bytes_mut()[at..at + value.len()].copy_from_slice(value);
    let sum = format::checksum(b.bytes());
    b.bytes_mut()[40..44].copy_from_slice(&sum.to_le_bytes());
    b
}

#[test]
fn every_damage_is_an_error() {
    let mut coin = Coin(5);
    let p = Random::new(&mut coin, 4, 5, 3, true);
    let good = p.encode("search");
    let bytes = good.bytes();
    assert!(Policy::from_bytes(bytes).is_ok());
    let check = |b: &Buffer| Policy::from_bytes(b.bytes()).map(|_| ());
    // Truncation at every length, and one byte too many.
    for len in 0..bytes.len() {
        let e = Policy::from_bytes(Buffer::from_bytes(&bytes[..len]).bytes()).unwrap_err();
        assert!(matches!(e, Error::Truncated), "length {len}: {e:?}");
    }
    let mut longer = bytes.to_vec();
    longer.extend_from_slice(&[0; 4]);
    assert_eq!(
        check(&Buffer::from_bytes(&longer)),
        Err(Error::LengthMismatch {
            expected: bytes.len(),
            got: bytes.len() + 4
        })
    );
    // Every single-bit flip is refused (no panic, and never silently accepted).
    for at in 0..bytes.len() {
        for bit in 0..8 {
            let mut b = Buffer::from_bytes(bytes);
            b.bytes_mut()[at] ^= 1 << bit;
            assert!(
                check(&b).is_err(),
                "flip of bit {bit} of byte {at} accepted"
            );
        }
    }
    let u32le = |v: u32| v.to_le_bytes();
    assert_eq!(check(&patched(bytes, 0, b"SAPSOMPX")), Err(Error::BadMagic));
    // A later version is refused by number, with its reason; version 2 reads
    // a table too (the same layout), but version 1 holds no other kind.
    for version in [0, format::VERSION + 1, u32::MAX] {
        assert_eq!(
            check(&patched(bytes, 8, &u32le(version))),
            Err(Error::UnsupportedVersion(version))
        );
    }
    let newer = Error::UnsupportedVersion(format::VERSION + 1).to_string();
    assert!(newer.contains("newer than this reader"), "{newer}");
    assert!(check(&patched(bytes, 8, &u32le(2))).is_ok());
    assert_eq!(
        check(&patched(bytes, 32, &u32le(1 | 1 << 8))),
        Err(Error::BadHeader)
    );
    for (at, value) in [
        (12, 32),
        (16, 0),
        (20, 0),
        (24, 0),
        (28, 0),
        (28, 257),
        (32, 2),
        (36, 4),
        (16, 1 << 20),
    ] {
        assert_eq!(
            check(&patched(bytes, at, &u32le(value))),
            Err(Error::BadHeader),
            "field {at} = {value}"
        );
    }
    assert_eq!(check(&patched(bytes, 44, b"\0earch")), Err(Error::BadName));
    assert_eq!(check(&patched(bytes, 44, b"se rch")), Err(Error::BadName));
    assert_eq!(check(&patched(bytes, 44 + 8, b"x")), Err(Error::BadName));
    assert_eq!(
        check(&patched(bytes, 64 + 4 * 7, &f32::NAN.to_le_bytes())),
        Err(Error::NonFiniteCodebook)
    );
    assert_eq!(
        check(&patched(bytes, 64 + 4 * 3, &f32::INFINITY.to_le_bytes())),
        Err(Error::NonFiniteCodebook)
    );
    let weights_at = 64 + 4 * 20 * 3;
    assert_eq!(
        check(&patched(bytes, weights_at, &(-1.0f32).to_le_bytes())),
        Err(Error::BadWeights)
    );
    let zeros = [0u8; 12];
    assert_eq!(
        check(&patched(bytes, weights_at, &zeros)),
        Err(Error::BadWeights)
    );
    let table_at = weights_at + 12;
    assert_eq!(
        check(&patched(bytes, table_at + 2, &[p.n_actions as u8])),
        Err(Error::BadTable)
    );
    // 21 units: 3 bytes of padding after the table, which must be zeros.
    let padded = Random::new(&mut coin, 3, 7, 1, false).encode("path");
    assert!(check(&padded).is_ok());
    let last = padded.bytes().len() - 1;
    assert_eq!(
        check(&patched(padded.bytes(), last, &[1])),
        Err(Error::BadTable)
    );
    let (words, len) = good.misaligned();
    // SAFETY: `words` holds 1 + len bytes.
    let shifted = unsafe { std::slice::from_raw_parts(words.as_ptr().cast::<u8>().add(1), len) };
    assert_eq!(Policy::from_bytes(shifted), Err(Error::Misaligned));
    // Every error explains itself.
    for e in [
        Error::Truncated,
        Error::BadMagic,
        Error::UnsupportedVersion(9),
        Error::Misaligned,
    ] {
        assert!(e.to_string().len() > 10);
    }
}

#[test]
fn the_writer_refuses_what_the_reader_would() {
    let meta = format::Meta {
        rows: 1,
        cols: 2,
        n_actions: 2,
        planner: "search",
    };
    let mut out = [0u8; 256];
    let ok = format::encode(&mut out, &meta, &[0.0, 1.0], None, &[0, 1]);
    assert_eq!(ok, Ok(format::encoded_len(2, 1, false).unwrap()));
    let enc = |meta: &format::Meta<'_>, cb: &[f32], w: Option<&[f32]>, t: &[u8], out: &mut [u8]| {
        format::encode(out, meta, cb, w, t)
    };
    assert_eq!(
        enc(&meta, &[0.0, f32::NAN], None, &[0, 1], &mut out),
        Err(Error::NonFiniteCodebook)
    );
    assert_eq!(
        enc(&meta, &[0.0, 1.0], None, &[0, 2], &mut out),
        Err(Error::BadTable)
    );
    assert_eq!(
        enc(&meta, &[0.0, 1.0], None, &[0], &mut out),
        Err(Error::BadTable)
    );
    assert_eq!(
        enc(&meta, &[0.0, 1.0], Some(&[0.0]), &[0, 1], &mut out),
        Err(Error::BadWeights)
    );
    assert!(matches!(
        enc(&meta, &[0.0, 1.0], Some(&[1.0, 1.0]), &[0, 1], &mut out),
        Err(Error::WrongDimension { .. })
    ));
    assert!(matches!(
        enc(&meta, &[0.0, 1.0, 2.0], None, &[0, 1], &mut out),
        Err(Error::WrongDimension { .. })
    ));
    let long = format::Meta {
        planner: "a-name-longer-than-twenty",
        ..meta
    };
    assert_eq!(
        enc(&long, &[0.0, 1.0], None, &[0, 1], &mut out),
        Err(Error::BadName)
    );
    let none = format::Meta {
        n_actions: 0,
        ..meta
    };
    assert_eq!(
        enc(&none, &[0.0, 1.0], None, &[0, 0], &mut out),
        Err(Error::BadHeader)
    );
    assert_eq!(
        enc(&meta, &[0.0, 1.0], None, &[0, 1], &mut out[..10]),
        Err(Error::BufferTooSmall { needed: 76 })
    );
}
