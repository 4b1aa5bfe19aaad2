//! Serialised FMU states: a header (magic, format version, GUID of the model), the state in
//! postcard's compact binary form, and a CRC-32 of everything before it. Loading checks the
//! header, the checksum and the exact length before trusting the body; the values in it are
//! then checked by the instance with the same rules as its setters.

use super::instance::FmuState;

const MAGIC: &[u8; 8] = b"SPHTHERM";
/// Bumped whenever [`FmuState`] or the framing changes shape (3: CRC-32 trailer, time kept
/// relative to the start; 8: the model's GUID and the surface maps' due times in the body;
/// 9: the flow's clock and the bulk correction of thermal acceleration; 10: the
/// through-flow's bookkeeping in the bulk correction).
pub const FORMAT_VERSION: u32 = 10;

pub fn serialize(guid: &str, state: &FmuState) -> Vec<u8> {
    let mut out = Vec::with_capacity(64 + 8 * state.inputs.len());
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    out.extend_from_slice(&(guid.len() as u32).to_le_bytes());
    out.extend_from_slice(guid.as_bytes());
    let mut out = postcard::to_extend(state, out).expect("FmuState serialises");
    let crc = crc32fast::hash(&out);
    out.extend_from_slice(&crc.to_le_bytes());
    out
}

pub fn deserialize(guid: &str, data: &[u8]) -> Result<FmuState, String> {
    let bad = |why: &str| format!("serialized FMU state rejected: {why}");
    if data.len() < 16 || &data[..8] != MAGIC {
        return Err(bad("it does not start with this FMU's header"));
    }
    let version = u32::from_le_bytes(data[8..12].try_into().expect("4 bytes"));
    if version != FORMAT_VERSION {
        return Err(bad(&format!(
            "format version {version}, this FMU reads version {FORMAT_VERSION}"
        )));
    }
    let len = u32::from_le_bytes(data[12..16].try_into().expect("4 bytes")) as usize;
    let saved_guid = data
        .get(16..16usize.saturating_add(len))
        .and_then(|g| std::str::from_utf8(g).ok())
        .ok_or_else(|| bad("truncated header"))?;
    if saved_guid != guid {
        return Err(bad(&format!(
            "it was saved by model {saved_guid}, this is {guid}"
        )));
    }
    let body_start = 16 + len;
    if data.len() < body_start + 4 {
        return Err(bad("truncated: no checksum"));
    }
    let (framed, trailer) = data.split_at(data.len() - 4);
    let stored = u32::from_le_bytes(trailer.try_into().expect("4 bytes"));
    let actual = crc32fast::hash(framed);
    if stored != actual {
        return Err(bad(&format!(
            "checksum mismatch (stored {stored:08x}, computed {actual:08x}): the {} bytes were \
             changed or cut after they were saved",
            data.len()
        )));
    }
    let (state, rest) = postcard::take_from_bytes::<FmuState>(&framed[body_start..])
        .map_err(|e| bad(&format!("corrupt body: {e}")))?;
    if !rest.is_empty() {
        return Err(bad(&format!(
            "{} bytes follow the state: expected exactly {} bytes",
            rest.len(),
            data.len() - rest.len()
        )));
    }
    Ok(state)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fmi2::state::State;

    fn state() -> FmuState {
        FmuState {
            guid: "{g}".into(),
            state: State::StepComplete,
            time: 1.5,
            start_time: 0.0,
            stop_time: Some(10.0),
            materials: vec![],
            inputs: vec![f64::NAN, 300.0],
            outputs: vec![1.0, 2.0],
            solver: None,
            maps: None,
        }
    }

    #[test]
    fn round_trip_and_checks() {
        let bytes = serialize("{g}", &state());
        let back = deserialize("{g}", &bytes).unwrap();
        assert_eq!(back.time, 1.5);
        assert!(back.inputs[0].is_nan() && back.inputs[1] == 300.0);
        assert!(deserialize("{other}", &bytes)
            .unwrap_err()
            .contains("saved by model"));
        let mut wrong = bytes.clone();
        wrong[8] = (FORMAT_VERSION + 1) as u8;
        assert!(deserialize("{g}", &wrong)
            .unwrap_err()
            .contains("format version"));
        assert!(deserialize("{g}", &bytes[..bytes.len() - 3]).is_err());
        assert!(deserialize("{g}", b"garbage").is_err());
    }

    #[test]
    fn every_single_bit_flip_and_every_truncation_is_refused() {
        let bytes = serialize("{g}", &state());
        for bit in 0..bytes.len() * 8 {
            let mut b = bytes.clone();
            b[bit / 8] ^= 1 << (bit % 8);
            assert!(deserialize("{g}", &b).is_err(), "bit {bit} flipped loads");
        }
        for n in 0..bytes.len() {
            assert!(deserialize("{g}", &bytes[..n]).is_err(), "cut at {n} loads");
        }
        println!(
            "{} bit flips and {} truncations of a {}-byte state, all refused",
            bytes.len() * 8,
            bytes.len(),
            bytes.len()
        );
    }

    #[test]
    fn trailing_bytes_are_refused_even_with_a_matching_checksum() {
        // A body followed by junk, re-checksummed: only the length check catches it.
        let bytes = serialize("{g}", &state());
        let mut framed = bytes[..bytes.len() - 4].to_vec();
        framed.extend_from_slice(&[0, 0, 0]);
        let crc = crc32fast::hash(&framed);
        framed.extend_from_slice(&crc.to_le_bytes());
        let err = deserialize("{g}", &framed).unwrap_err();
        assert!(err.contains("3 bytes follow the state"), "{err}");
    }
}
