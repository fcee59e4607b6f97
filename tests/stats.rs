//! Integration tests of the random streams: the golden first draws.
use driveby::noise::stream::{Purpose, slot_stream, standard_normals};
use rand_chacha::rand_core::RngCore;

/// The first words and normals of (seed 1, each purpose, realisation 0) against
/// `tests/data/golden/noise_first_draws.json`, frozen when the generator was written (see the
/// file's note; independently verified with a plain-Python ChaCha8). Words must be identical
/// (a change means rand_chacha's output or our keying changed); normals agree to 1e-14, which
/// leaves room for a last-bit difference of the platform's ln/sin/cos.
#[test]
fn noise_first_draws_match_the_frozen_golden_file() {
    let text = include_str!("data/golden/noise_first_draws.json");
    let doc: serde_json::Value = serde_json::from_str(text).expect("golden file is JSON");
    let seed = doc["seed"].as_u64().expect("seed");
    let realisation = doc["realisation"].as_u64().expect("realisation");
    let draws = doc["draws"].as_array().expect("draws");
    // Every purpose has an entry at slot 0.
    for p in Purpose::ALL {
        assert!(
            draws
                .iter()
                .any(|d| d["id"].as_u64() == Some(p.id()) && d["slot"] == 0),
            "purpose {} (id {}) missing from the golden file",
            p.name(),
            p.id()
        );
    }
    for d in draws {
        let id = d["id"].as_u64().expect("id");
        let purpose = *Purpose::ALL
            .iter()
            .find(|p| p.id() == id)
            .expect("known purpose id");
        assert_eq!(
            d["purpose"].as_str(),
            Some(purpose.name()),
            "name of purpose id {id}"
        );
        let slot = d["slot"].as_u64().expect("slot");
        let mut rng = slot_stream(seed, purpose, realisation, slot);
        for (i, w) in d["words_u64"].as_array().expect("words").iter().enumerate() {
            let want = u64::from_str_radix(w.as_str().expect("hex").trim_start_matches("0x"), 16)
                .expect("hex word");
            let got = rng.next_u64();
            assert_eq!(
                got,
                want,
                "{} slot {slot}, word {i}: got {got:#018x}, expected {want:#018x}",
                purpose.name()
            );
        }
        let want: Vec<f64> = d["normals"]
            .as_array()
            .expect("normals")
            .iter()
            .map(|v| v.as_f64().expect("number"))
            .collect();
        let mut rng = slot_stream(seed, purpose, realisation, slot);
        let mut got = vec![0.0; want.len()];
        standard_normals(&mut rng, &mut got);
        for (i, (g, w)) in got.iter().zip(&want).enumerate() {
            assert!(
                (g - w).abs() <= 1e-14,
                "{} slot {slot}, normal {i}: got {g}, expected {w}, difference {}, tolerance 1e-14",
                purpose.name(),
                (g - w).abs()
            );
        }
    }
}
