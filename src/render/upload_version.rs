//! A pass's upload, kept to tell whether the next is the same. Its version counts the changes, so a
//! cached layer's key can hold "what this pass uploaded" as one number and compare it exactly.

/// The bytes a pass uploaded last, and how many times they have changed.
#[derive(Debug, Default)]
pub struct UploadVersion {
    bytes: Vec<u8>,
    /// 0 until the first upload.
    version: u64,
}

impl UploadVersion {
    /// Records this frame's upload and returns its version: the last one's when the bytes are the
    /// same, a new one when they differ.
    pub fn record(&mut self, bytes: Vec<u8>) -> u64 {
        if self.version == 0 || bytes != self.bytes {
            self.version += 1;
            self.bytes = bytes;
        }
        self.version
    }

    /// The version of the last upload (0: none yet).
    pub fn current(&self) -> u64 {
        self.version
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_version_moves_exactly_when_the_bytes_change() {
        let mut u = UploadVersion::default();
        assert_eq!(u.current(), 0);
        let first = u.record(Vec::new());
        assert_eq!(
            first, 1,
            "the first upload, even an empty one, is a version"
        );
        assert_eq!(u.record(Vec::new()), first);
        let second = u.record(vec![1, 2]);
        assert_ne!(second, first);
        assert_eq!(u.record(vec![1, 2]), second);
        assert_ne!(
            u.record(Vec::new()),
            second,
            "back to an old upload is a change too"
        );
    }
}
