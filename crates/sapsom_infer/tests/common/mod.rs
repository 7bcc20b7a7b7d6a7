//! Random artifacts for the tests.
#![allow(dead_code)]

use sapsom_infer::format;

/// xorshift64* draws.
pub struct Coin(pub u64);

impl Coin {
    pub fn bits(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }

    /// Uniform in [-1, 1).
    pub fn uniform(&mut self) -> f32 {
        (self.bits() >> 40) as f32 / (1u64 << 23) as f32 - 1.0
    }

    pub fn below(&mut self, n: usize) -> usize {
        (self.bits() % n as u64) as usize
    }

    /// A feature-major codebook of `n` units in `dim` features made of
    /// `distinct` random units copied all over the map: every distance
    /// appears many times (exact ties, in every lane).
    pub fn tied_codebook(&mut self, n: usize, dim: usize, distinct: usize) -> Vec<f32> {
        let units: Vec<Vec<f32>> = (0..distinct)
            .map(|_| (0..dim).map(|_| self.uniform()).collect())
            .collect();
        let pick: Vec<usize> = (0..n).map(|_| self.below(distinct)).collect();
        let mut codebook = vec![0.0f32; n * dim];
        for (j, &p) in pick.iter().enumerate() {
            for i in 0..dim {
                codebook[i * n + j] = units[p][i];
            }
        }
        codebook
    }
}

/// 4-byte aligned bytes.
pub struct Buffer {
    words: Vec<u32>,
    len: usize,
}

impl Buffer {
    pub fn new(len: usize) -> Self {
        Self {
            words: vec![0; len.div_ceil(4) + 1],
            len,
        }
    }

    pub fn from_bytes(bytes: &[u8]) -> Self {
        let mut b = Self::new(bytes.len());
        b.bytes_mut().copy_from_slice(bytes);
        b
    }

    pub fn bytes(&self) -> &[u8] {
        // SAFETY: `len <= 4 * words.len()` bytes inside `words`, borrowed shared.
        unsafe { std::slice::from_raw_parts(self.words.as_ptr().cast::<u8>(), self.len) }
    }

    pub fn bytes_mut(&mut self) -> &mut [u8] {
        // SAFETY: as in `bytes`, borrowed exclusively.
        unsafe { std::slice::from_raw_parts_mut(self.words.as_mut_ptr().cast::<u8>(), self.len) }
    }

    /// The same bytes one byte past an aligned address.
    pub fn misaligned(&self) -> (Vec<u32>, usize) {
        let mut words = vec![0u32; self.len.div_ceil(4) + 1];
        // SAFETY: 1 + len <= 4 * words.len() bytes inside `words`.
        let bytes = unsafe {
            std::slice::from_raw_parts_mut(words.as_mut_ptr().cast::<u8>(), self.len + 1)
        };
        bytes[1..].copy_from_slice(self.bytes());
        (words, self.len)
    }
}

/// A random policy: `rows x cols` units of dimension `dim`.
pub struct Random {
    pub rows: usize,
    pub cols: usize,
    pub codebook: Vec<f32>,
    pub weights: Option<Vec<f32>>,
    pub table: Vec<u8>,
    pub n_actions: usize,
}

impl Random {
    pub fn new(coin: &mut Coin, rows: usize, cols: usize, dim: usize, weighted: bool) -> Self {
        let n = rows * cols;
        let n_actions = 1 + coin.below(5);
        Self {
            rows,
            cols,
            codebook: (0..n * dim).map(|_| coin.uniform()).collect(),
            // Some weights exactly 0, to take the skipping path.
            weights: weighted.then(|| {
                let mut w: Vec<f32> = (0..dim)
                    .map(|i| {
                        if i % 3 == 1 {
                            0.0
                        } else {
                            1e-3 + coin.uniform().abs() * 10.0
                        }
                    })
                    .collect();
                w[0] = 1.0;
                w
            }),
            table: (0..n).map(|_| coin.below(n_actions) as u8).collect(),
            n_actions,
        }
    }

    pub fn encode(&self, planner: &str) -> Buffer {
        let n = self.rows * self.cols;
        let dim = self.codebook.len() / n;
        let mut buffer = Buffer::new(format::encoded_len(n, dim, self.weights.is_some()).unwrap());
        let meta = format::Meta {
            rows: self.rows,
            cols: self.cols,
            n_actions: self.n_actions,
            planner,
        };
        let len = format::encode(
            buffer.bytes_mut(),
            &meta,
            &self.codebook,
            self.weights.as_deref(),
            &self.table,
        )
        .unwrap();
        assert_eq!(len, buffer.bytes().len());
        buffer
    }
}
