//! Reads and writes at an offset of a file, without moving a shared cursor, so that several
//! threads can read one weight file's trials at once: `pread`/`pwrite` on Unix, `ReadFile` and
//! `WriteFile` with an offset on Windows (which may return short counts: looped here).

use std::fs::File;
use std::io;

/// Fills `buffer` from `offset`; `UnexpectedEof` where the file ends first.
pub fn read_exact_at(file: &File, buffer: &mut [u8], offset: u64) -> io::Result<()> {
    #[cfg(unix)]
    {
        std::os::unix::fs::FileExt::read_exact_at(file, buffer, offset)
    }
    #[cfg(windows)]
    {
        let (mut buffer, mut offset) = (buffer, offset);
        while !buffer.is_empty() {
            match std::os::windows::fs::FileExt::seek_read(file, buffer, offset) {
                Ok(0) => return Err(io::ErrorKind::UnexpectedEof.into()),
                Ok(n) => {
                    buffer = &mut buffer[n..];
                    offset += n as u64;
                }
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) => return Err(e),
            }
        }
        Ok(())
    }
}

/// Writes all of `bytes` at `offset`.
pub fn write_all_at(file: &File, bytes: &[u8], offset: u64) -> io::Result<()> {
    #[cfg(unix)]
    {
        std::os::unix::fs::FileExt::write_all_at(file, bytes, offset)
    }
    #[cfg(windows)]
    {
        let (mut bytes, mut offset) = (bytes, offset);
        while !bytes.is_empty() {
            match std::os::windows::fs::FileExt::seek_write(file, bytes, offset) {
                Ok(0) => return Err(io::ErrorKind::WriteZero.into()),
                Ok(n) => {
                    bytes = &bytes[n..];
                    offset += n as u64;
                }
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) => return Err(e),
            }
        }
        Ok(())
    }
}

/// The block size of `file`'s filesystem where it says one, else 4 KiB.
#[cfg(unix)]
pub fn block_size(file: &File) -> io::Result<u64> {
    Ok(
        match std::os::unix::fs::MetadataExt::blksize(&file.metadata()?) {
            size @ 512..=1_048_576 if size.is_power_of_two() => size,
            _ => 4096,
        },
    )
}

/// 4 KiB, NTFS's default cluster: the file's metadata does not say its filesystem's.
#[cfg(not(unix))]
pub fn block_size(_: &File) -> io::Result<u64> {
    Ok(4096)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn positioned_writes_and_reads_meet_at_their_offsets() {
        let dir = tempfile::tempdir().unwrap();
        let file = std::fs::OpenOptions::new()
            .create(true)
            .truncate(true)
            .read(true)
            .write(true)
            .open(dir.path().join("f"))
            .unwrap();
        write_all_at(&file, b"tail", 4096).unwrap();
        write_all_at(&file, b"head", 0).unwrap();
        let mut read = [0u8; 4];
        read_exact_at(&file, &mut read, 4096).unwrap();
        assert_eq!(&read, b"tail");
        read_exact_at(&file, &mut read, 0).unwrap();
        assert_eq!(&read, b"head");
        // The gap reads as zeros; past the end is an error, not a short read.
        read_exact_at(&file, &mut read, 100).unwrap();
        assert_eq!(read, [0; 4]);
        let error = read_exact_at(&file, &mut read, 4098).unwrap_err();
        assert_eq!(error.kind(), io::ErrorKind::UnexpectedEof);
        let block = block_size(&file).unwrap();
        assert!(
            block.is_power_of_two() && (512..=1 << 20).contains(&block),
            "{block}"
        );
    }
}
