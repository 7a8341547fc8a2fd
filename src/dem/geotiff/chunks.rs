//! A large single band of Float32 read chunk by chunk (strips or tiles) on every core. Where
//! the chunks are DEFLATE-compressed or not compressed, without a predictor or with the
//! floating-point one (what lavascape and most of GDAL's Float32 DEMs are), lavascape
//! inflates them and undoes the predictor itself; other layouts are decoded by the tiff
//! crate, a decoder per thread. Either way the values `read_image` gives.

use std::fs::File;
use std::io::{BufReader, Read, Seek, SeekFrom};

use rayon::prelude::*;
use tiff::decoder::{ChunkType, Decoder, Limits};
use tiff::tags::{ByteOrder, Tag};
use tiff::{TiffError, TiffFormatError, TiffResult};

/// Opens the file again, for a reader of its own on another thread.
pub(super) type Reopen<'a> = &'a (dyn Fn() -> std::io::Result<BufReader<File>> + Sync);

/// Nodes from which a single band of Float32 is decoded chunk by chunk on every core
/// (`lavascape info` of a 10,000 x 10,000 DEM written by lavascape: 1.2-1.5 s on two threads;
/// 2.9 s on one with the tiff crate, docs/performance.md, "A large DEM").
pub(super) const PARALLEL_READ_NODES: usize = 1 << 20;

/// A chunk to decode: its index, its values' width and height in the grid, and its stored
/// width and height (a tile's are its whole tile, past the grid's edge too).
#[derive(Clone, Copy)]
struct Chunk {
    index: u32,
    width: usize,
    height: usize,
    stored_width: usize,
    stored_height: usize,
}

/// Where and how the chunks are stored, for a layout lavascape decodes itself.
struct RawLayout {
    offsets: Vec<u64>,
    counts: Vec<u64>,
    deflate: bool,
    /// The floating-point predictor (TIFF Technical Note 3): each stored row's bytes by
    /// significance, each the difference from the one before. Read most significant first
    /// whatever the file's byte order, as the tiff crate reads them, so that every decoder
    /// gives the same bytes: `read::decode` turns a big-endian file's back, once, for all.
    fp_predictor: bool,
    big_endian: bool,
    file_len: u64,
    /// The most bytes a chunk may decode to (the decoder's limit).
    max_chunk_bytes: usize,
}

impl RawLayout {
    /// The layout of the image `dec` reads, where lavascape decodes it itself: DEFLATE or
    /// none, no predictor or the floating-point one; else None.
    fn of<R: Read + Seek>(dec: &mut Decoder<R>, file_len: u64, limits: &Limits) -> Option<Self> {
        let compression: u16 = dec.find_tag_unsigned(Tag::Compression).ok()?.unwrap_or(1);
        let predictor: u16 = dec.find_tag_unsigned(Tag::Predictor).ok()?.unwrap_or(1);
        if !matches!(compression, 1 | 8 | 32946) || !matches!(predictor, 1 | 3) {
            return None;
        }
        let (offsets, counts) = match dec.get_chunk_type() {
            ChunkType::Strip => (Tag::StripOffsets, Tag::StripByteCounts),
            ChunkType::Tile => (Tag::TileOffsets, Tag::TileByteCounts),
        };
        Some(RawLayout {
            offsets: dec.get_tag_u64_vec(offsets).ok()?,
            counts: dec.get_tag_u64_vec(counts).ok()?,
            deflate: compression != 1,
            fp_predictor: predictor == 3,
            big_endian: matches!(dec.byte_order(), ByteOrder::BigEndian),
            file_len,
            max_chunk_bytes: limits.decoding_buffer_size,
        })
    }

    /// Chunk `c` into `band` (the grid's rows it covers, `cols` a row) from column `x0`;
    /// `bytes` and `packed` are the thread's buffers, reused from chunk to chunk.
    fn decode_into(
        &self,
        file: &mut BufReader<File>,
        c: &Chunk,
        buffers: &mut (Vec<u8>, Vec<u8>),
        band: &mut [f32],
        cols: usize,
        x0: usize,
    ) -> TiffResult<()> {
        let inconsistent = || TiffError::FormatError(TiffFormatError::InconsistentSizesEncountered);
        let k = c.index as usize;
        let (&offset, &count) = self
            .offsets
            .get(k)
            .zip(self.counts.get(k))
            .ok_or_else(inconsistent)?;
        if offset
            .checked_add(count)
            .is_none_or(|end| end > self.file_len)
        {
            return Err(inconsistent());
        }
        let want = c
            .stored_width
            .checked_mul(c.stored_height)
            .and_then(|n| n.checked_mul(4))
            .filter(|&n| n <= self.max_chunk_bytes)
            .ok_or(TiffError::LimitsExceeded)?;
        let (packed, inflated) = buffers;
        packed.resize(count as usize, 0);
        file.seek(SeekFrom::Start(offset))?;
        file.read_exact(packed)?;
        let bytes = if self.deflate {
            inflated.clear();
            inflated.reserve(want);
            flate2::Decompress::new(true)
                .decompress_vec(packed, inflated, flate2::FlushDecompress::Finish)
                .map_err(|e| TiffError::IoError(std::io::Error::other(e)))?;
            inflated
        } else {
            packed
        };
        if bytes.len() < want {
            return Err(inconsistent());
        }
        let (n, w) = (c.stored_width, c.width);
        for (r, row) in bytes[..want]
            .chunks_exact_mut(4 * n.max(1))
            .take(c.height)
            .enumerate()
        {
            let out = band
                .get_mut(r * cols + x0..r * cols + x0 + w)
                .ok_or_else(inconsistent)?;
            if self.fp_predictor {
                let mut acc = 0u8;
                for b in row.iter_mut() {
                    acc = acc.wrapping_add(*b);
                    *b = acc;
                }
                let (p0, rest) = row.split_at(n);
                let (p1, rest) = rest.split_at(n);
                let (p2, p3) = rest.split_at(n);
                for (i, o) in out.iter_mut().enumerate() {
                    *o = f32::from_be_bytes([p0[i], p1[i], p2[i], p3[i]]);
                }
            } else {
                for (o, b) in out.iter_mut().zip(row.chunks_exact(4)) {
                    let b = [b[0], b[1], b[2], b[3]];
                    *o = if self.big_endian {
                        f32::from_be_bytes(b)
                    } else {
                        f32::from_le_bytes(b)
                    };
                }
            }
        }
        Ok(())
    }
}

/// A single band of Float32 samples (`cols` x `rows`), its strips or tiles decoded in
/// parallel straight into the grid, a band of rows (a strip, a row of tiles) per task, each
/// worker reading the file `reopen` opens again; the values `read_image` gives.
pub(super) fn read_f32_chunks<R: Read + Seek>(
    dec: &mut Decoder<R>,
    reopen: Reopen,
    limits: &Limits,
    cols: usize,
    rows: usize,
) -> TiffResult<Vec<f32>> {
    let (count, tiles) = match dec.get_chunk_type() {
        ChunkType::Strip => (dec.strip_count()?, false),
        ChunkType::Tile => (dec.tile_count()?, true),
    };
    let (cw, ch) = dec.chunk_dimensions();
    let (cw, ch) = (cw.max(1) as usize, ch.max(1) as usize);
    let across = if tiles { cols.div_ceil(cw) } else { 1 };
    let chunks: Vec<Chunk> = (0..count)
        .map(|index| {
            let (w, h) = dec.chunk_data_dimensions(index);
            let (width, height) = (w as usize, h as usize);
            Chunk {
                index,
                width,
                height,
                stored_width: if tiles { cw } else { width },
                stored_height: if tiles { ch } else { height },
            }
        })
        .collect();
    if chunks.len() != rows.div_ceil(ch) * across {
        return Err(TiffError::FormatError(
            TiffFormatError::InconsistentSizesEncountered,
        ));
    }
    let file_len = reopen()?.get_ref().metadata()?.len();
    let raw = RawLayout::of(dec, file_len, limits);
    let mut z = vec![0.0f32; cols * rows];
    let io = |e: &std::io::Error| TiffError::IoError(std::io::Error::new(e.kind(), e.to_string()));
    let bands = z
        .par_chunks_mut(ch.saturating_mul(cols))
        .zip(chunks.par_chunks(across));
    match &raw {
        Some(layout) => bands.try_for_each_init(
            || (reopen(), (Vec::new(), Vec::new())),
            |(file, buffers), (band, row_of_chunks)| {
                let file = file.as_mut().map_err(|e| io(e))?;
                for (t, c) in row_of_chunks.iter().enumerate() {
                    layout.decode_into(file, c, buffers, band, cols, t * cw)?;
                }
                Ok::<(), TiffError>(())
            },
        ),
        None => bands.try_for_each_init(
            || Ok(Decoder::new(reopen()?)?.with_limits(limits.clone())),
            |d: &mut TiffResult<Decoder<BufReader<File>>>, (band, row_of_chunks)| {
                let d = d
                    .as_mut()
                    .map_err(|e| TiffError::IoError(std::io::Error::other(e.to_string())))?;
                for (t, c) in row_of_chunks.iter().enumerate() {
                    // The tiff crate gives the chunk's values in the grid, `c.width` a row.
                    let mut bytes = vec![0u8; c.width * c.height * 4];
                    d.read_chunk_bytes(c.index, &mut bytes)?;
                    for (r, row) in bytes.chunks_exact(4 * c.width.max(1)).enumerate() {
                        let at = r * cols + t * cw;
                        let out = band
                            .get_mut(at..at + c.width)
                            .ok_or(TiffError::FormatError(
                                TiffFormatError::InconsistentSizesEncountered,
                            ))?;
                        for (o, b) in out.iter_mut().zip(row.chunks_exact(4)) {
                            *o = f32::from_ne_bytes([b[0], b[1], b[2], b[3]]);
                        }
                    }
                }
                Ok(())
            },
        ),
    }?;
    Ok(z)
}
