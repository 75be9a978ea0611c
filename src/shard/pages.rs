//! The 16 edge lists of a scene shard read straight from their Parquet pages into the model
//! contract's int64 lists, for `htkit eval`.
//!
//! The edge lists are most of a shard's values (about 32,000 per scene of the shared data).
//! Through Arrow each page's levels are expanded into level arrays, rebuilt into list arrays,
//! and the values copied out and widened to int64 afterwards. Here the levels are scanned run
//! by run for the row starts and the empty lists, and the values are un-split (or read, when
//! PLAIN) straight into each row's int64 list. This covers the pages htkit writes and the
//! plain forms other writers use: data pages v1 or v2, RLE levels, PLAIN or BYTE_STREAM_SPLIT
//! values, any codec. A file whose edge columns are laid out otherwise (dictionary-encoded,
//! delta-encoded, nullable lists: a shard rewritten by another tool) is read through Arrow
//! instead; [`EdgePages::open`] tells which.

use parquet::basic::{Encoding, Type as PhysicalType};
use parquet::column::page::{Page, PageReader};
use parquet::file::reader::{FileReader, SerializedFileReader};
use std::fs::File;
use std::path::Path;

use crate::scene::RELATION_NAMES;

/// One edge list of a scene: flat (u, v) pairs, and the largest of them as read (a negative
/// index counts as 2^31 or more), so that the range check needs no second pass.
#[derive(Debug, Default, Clone, PartialEq)]
pub struct EdgeList {
    pub values: Vec<i64>,
    pub largest: u32,
}

/// The edge lists of one scene, in [`RELATION_NAMES`] order.
pub type SceneEdges = Vec<EdgeList>;

/// Reads the edge lists of a scene shard, in row order, a few rows at a time.
pub struct EdgePages {
    file: SerializedFileReader<File>,
    /// Leaf column index of each relation.
    leaves: Vec<usize>,
    /// Next row group to open.
    next_group: usize,
    /// Rows of the open row group not read yet.
    rows_left: usize,
    columns: Vec<EdgeColumn>,
}

impl EdgePages {
    /// Opens a scene shard's edge columns; `Ok(None)` when they are not in a form read here
    /// (then read them through Arrow).
    pub fn open(path: &Path) -> Result<Option<EdgePages>, String> {
        let file = File::open(path).map_err(|e| format!("cannot open: {e}"))?;
        let file = SerializedFileReader::new(file).map_err(|e| format!("not a readable Parquet file: {e}"))?;
        let meta = file.metadata();
        let schema = meta.file_metadata().schema_descr();
        let mut leaves = Vec::with_capacity(RELATION_NAMES.len());
        for name in RELATION_NAMES {
            let leaf = (0..schema.num_columns()).find(|&i| schema.column(i).path().parts().first().map(String::as_str) == Some(name));
            let Some(leaf) = leaf else { return Ok(None) };
            let c = schema.column(leaf);
            // A non-null list of non-null int32: one repetition and one definition level.
            if c.path().parts().len() != 3 || c.physical_type() != PhysicalType::INT32 || c.max_rep_level() != 1 || c.max_def_level() != 1 {
                return Ok(None);
            }
            leaves.push(leaf);
        }
        for group in meta.row_groups() {
            for &leaf in &leaves {
                let chunk = group.column(leaf);
                let plain = chunk.encodings().all(|e| matches!(e, Encoding::PLAIN | Encoding::RLE | Encoding::BYTE_STREAM_SPLIT));
                if chunk.dictionary_page_offset().is_some() || !plain {
                    return Ok(None);
                }
            }
        }
        Ok(Some(EdgePages { file, leaves, next_group: 0, rows_left: 0, columns: Vec::new() }))
    }

    /// The edge lists of the next `n` rows.
    pub fn next_rows(&mut self, n: usize) -> Result<Vec<SceneEdges>, String> {
        let mut out: Vec<SceneEdges> = (0..n).map(|_| Vec::with_capacity(RELATION_NAMES.len())).collect();
        let mut done = 0;
        while done < n {
            if self.rows_left == 0 {
                self.open_group(n - done)?;
            }
            let k = self.rows_left.min(n - done);
            for column in &mut self.columns {
                let rows = column.next_rows(k)?;
                if rows.len() != k {
                    return Err(format!("column `{}`: row group {} ends after {} of its rows", column.name, self.next_group - 1, rows.len()));
                }
                for (scene, row) in out[done..done + k].iter_mut().zip(rows) {
                    scene.push(row);
                }
            }
            self.rows_left -= k;
            done += k;
        }
        Ok(out)
    }

    fn open_group(&mut self, wanted: usize) -> Result<(), String> {
        let g = self.next_group;
        if g >= self.file.num_row_groups() {
            return Err(format!("{wanted} more rows asked for than the file has"));
        }
        let group = self.file.get_row_group(g).map_err(|e| format!("row group {g}: {e}"))?;
        self.columns = Vec::with_capacity(self.leaves.len());
        for (name, &leaf) in RELATION_NAMES.iter().zip(&self.leaves) {
            let pages = group.get_column_page_reader(leaf).map_err(|e| format!("column `{name}`, row group {g}: {e}"))?;
            self.columns.push(EdgeColumn { name, group: g, pages, page: None, open: None, row_starts: Vec::new(), empties: Vec::new() });
        }
        self.rows_left = usize::try_from(group.metadata().num_rows()).map_err(|_| format!("row group {g}: negative row count"))?;
        self.next_group += 1;
        Ok(())
    }
}

/// One edge column's pages in one row group.
struct EdgeColumn {
    name: &'static str,
    group: usize,
    pages: Box<dyn PageReader>,
    page: Option<PageState>,
    /// The row being read: opened at its first level, closed at the next row's first level
    /// (a row may go on into the next page) or at the end of the column chunk.
    open: Option<EdgeList>,
    /// Level positions in the current page where a row starts (repetition level 0).
    row_starts: Vec<u32>,
    /// Level positions in the current page of empty lists (definition level 0).
    empties: Vec<u32>,
}

/// Where reading stands in one data page.
struct PageState {
    page: Page,
    /// Byte offset of the values in the page buffer.
    values_at: usize,
    num_levels: usize,
    num_values: usize,
    split: bool,
    level: usize,
    value: usize,
    next_start: usize,
    next_empty: usize,
}

impl EdgeColumn {
    fn err(&self, what: impl std::fmt::Display) -> String {
        format!("column `{}`, row group {}: {what}", self.name, self.group)
    }

    /// Up to `n` complete rows; fewer only at the end of the column chunk.
    fn next_rows(&mut self, n: usize) -> Result<Vec<EdgeList>, String> {
        let mut rows = Vec::with_capacity(n);
        while rows.len() < n {
            if self.page.as_ref().is_none_or(|p| p.level == p.num_levels) {
                match self.pages.next() {
                    Some(page) => {
                        let page = page.map_err(|e| self.err(e))?;
                        self.load(page)?;
                        continue;
                    }
                    None => match self.open.take() {
                        Some(row) => {
                            rows.push(row);
                            continue;
                        }
                        None => break,
                    },
                }
            }
            let Some(st) = self.page.as_mut() else { break };
            if self.row_starts.get(st.next_start).is_some_and(|&s| s as usize == st.level) {
                if let Some(row) = self.open.take() {
                    rows.push(row);
                    if rows.len() == n {
                        break;
                    }
                }
                self.open = Some(EdgeList::default());
                st.next_start += 1;
            }
            // Levels st.level..end belong to the open row.
            let end = self.row_starts.get(st.next_start).map_or(st.num_levels, |&s| s as usize);
            let mut empty = 0;
            while self.empties.get(st.next_empty).is_some_and(|&e| (e as usize) < end) {
                st.next_empty += 1;
                empty += 1;
            }
            let Some(row) = self.open.as_mut() else {
                return Err(format!("column `{}`, row group {}: the first page does not start a row", self.name, self.group));
            };
            if empty > 0 && (empty != 1 || end - st.level != 1 || !row.values.is_empty()) {
                return Err(format!("column `{}`, row group {}: an empty list with values", self.name, self.group));
            }
            let count = end - st.level - empty;
            let buf = page_buffer(&st.page).get(st.values_at..).unwrap_or_default();
            let largest = push_values(&mut row.values, buf, st.num_values, st.split, st.value, count);
            row.largest = row.largest.max(largest);
            st.value += count;
            st.level = end;
        }
        Ok(rows)
    }

    /// Decodes a data page's levels into row starts and empty lists.
    fn load(&mut self, page: Page) -> Result<(), String> {
        let (num_levels, encoding, rep, def, values_at) = match &page {
            Page::DataPage { buf, num_values, encoding, def_level_encoding, rep_level_encoding, .. } => {
                if *def_level_encoding != Encoding::RLE || *rep_level_encoding != Encoding::RLE {
                    return Err(self.err(format!("levels encoded {rep_level_encoding} / {def_level_encoding}, expected RLE")));
                }
                let rep = length_prefixed(buf, 0).ok_or_else(|| self.err("repetition levels past the page end"))?;
                let def = length_prefixed(buf, rep.end).ok_or_else(|| self.err("definition levels past the page end"))?;
                (*num_values as usize, *encoding, rep.start..rep.end, def.start..def.end, def.end)
            }
            Page::DataPageV2 { buf, num_values, encoding, def_levels_byte_len, rep_levels_byte_len, .. } => {
                let (r, d) = (*rep_levels_byte_len as usize, *def_levels_byte_len as usize);
                if r + d > buf.len() {
                    return Err(self.err("levels past the page end"));
                }
                (*num_values as usize, *encoding, 0..r, r..r + d, r + d)
            }
            Page::DictionaryPage { .. } => return Err(self.err("a dictionary page (the file's metadata named none)")),
        };
        let split = match encoding {
            Encoding::BYTE_STREAM_SPLIT => true,
            Encoding::PLAIN => false,
            other => return Err(self.err(format!("values encoded {other}, expected PLAIN or BYTE_STREAM_SPLIT"))),
        };
        let buf = page_buffer(&page);
        self.row_starts.clear();
        self.empties.clear();
        zero_levels(&buf[rep], num_levels, &mut self.row_starts).map_err(|e| self.err(format!("repetition levels: {e}")))?;
        zero_levels(&buf[def], num_levels, &mut self.empties).map_err(|e| self.err(format!("definition levels: {e}")))?;
        let num_values = num_levels - self.empties.len();
        if buf.len() - values_at != 4 * num_values {
            return Err(self.err(format!("{} value bytes for {num_values} values", buf.len() - values_at)));
        }
        self.page = Some(PageState { page, values_at, num_levels, num_values, split, level: 0, value: 0, next_start: 0, next_empty: 0 });
        Ok(())
    }
}

fn page_buffer(page: &Page) -> &[u8] {
    match page {
        Page::DataPage { buf, .. } | Page::DataPageV2 { buf, .. } | Page::DictionaryPage { buf, .. } => buf,
    }
}

/// The byte range of a run of levels written after a 4-byte little-endian length (data pages v1).
fn length_prefixed(buf: &[u8], at: usize) -> Option<std::ops::Range<usize>> {
    let len = buf.get(at..at + 4)?;
    let len = u32::from_le_bytes([len[0], len[1], len[2], len[3]]) as usize;
    let range = at + 4..at + 4 + len;
    (range.end <= buf.len()).then_some(range)
}

/// Appends values `from..from + count` of a page's `num_values` int32 values, widened to int64,
/// and gives the largest of them as u32. Two plain passes, each of which vectorises (a 64-bit
/// maximum does not, on baseline x86-64).
fn push_values(row: &mut Vec<i64>, values: &[u8], num_values: usize, split: bool, from: usize, count: usize) -> u32 {
    if split {
        // BYTE_STREAM_SPLIT: byte j of every value is in stream j.
        let stream = |j: usize| &values[j * num_values + from..j * num_values + from + count];
        let (b0, b1, b2, b3) = (stream(0), stream(1), stream(2), stream(3));
        let quads = || b0.iter().zip(b1).zip(b2).zip(b3).map(|(((&a, &b), &c), &d)| [a, b, c, d]);
        row.extend(quads().map(|q| i32::from_le_bytes(q) as i64));
        quads().fold(0, |m, q| m.max(u32::from_le_bytes(q)))
    } else {
        let quads = || values[4 * from..4 * (from + count)].chunks_exact(4).map(|x| [x[0], x[1], x[2], x[3]]);
        row.extend(quads().map(|q| i32::from_le_bytes(q) as i64));
        quads().fold(0, |m, q| m.max(u32::from_le_bytes(q)))
    }
}

/// Positions of the levels equal to 0 among the first `n` levels of a 1-bit RLE /
/// bit-packed hybrid run (the encoding of levels whose maximum is 1).
pub fn zero_levels(data: &[u8], n: usize, out: &mut Vec<u32>) -> Result<(), String> {
    let (mut at, mut i) = (0usize, 0usize);
    while i < n {
        let header = uleb128(data, &mut at).ok_or("a run header past the end")?;
        let count = usize::try_from(header >> 1).map_err(|_| "a run too long")?;
        if header & 1 == 0 {
            // RLE run: `count` copies of one value, in one byte.
            let value = *data.get(at).ok_or("an RLE run's value past the end")?;
            at += 1;
            let count = count.min(n - i);
            match value {
                0 => out.extend(i as u32..(i + count) as u32),
                1 => {}
                v => return Err(format!("level {v} in a 1-bit run")),
            }
            i += count;
        } else {
            // Bit-packed: `count` groups of 8 levels, one byte each, lowest bit first.
            let bytes = data.get(at..at + count).ok_or("bit-packed levels past the end")?;
            at += count;
            for (g, &byte) in bytes.iter().enumerate() {
                if byte == 0xff {
                    continue;
                }
                for bit in 0..8 {
                    let p = i + 8 * g + bit;
                    if p < n && (byte >> bit) & 1 == 0 {
                        out.push(p as u32);
                    }
                }
            }
            i += 8 * count;
        }
    }
    Ok(())
}

fn uleb128(data: &[u8], at: &mut usize) -> Option<u64> {
    let mut value = 0u64;
    for shift in (0..64).step_by(7) {
        let byte = *data.get(*at)?;
        *at += 1;
        value |= u64::from(byte & 0x7f) << shift;
        if byte & 0x80 == 0 {
            return Some(value);
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zero_levels_of_rle_and_bit_packed_runs() {
        // Bit-packed group of 8 (header 0b11): levels 0,1,1,0,1,1,1,1 = 0b1111_0110;
        // then an RLE run of 5 ones (header 5 << 1 = 10), then an RLE run of 3 zeros.
        let data = [0b11, 0b1111_0110, 10, 1, 6, 0];
        let mut out = Vec::new();
        zero_levels(&data, 16, &mut out).unwrap();
        assert_eq!(out, [0, 3, 13, 14, 15]);
        // Only the first n levels count (bit-packed groups pad to 8).
        out.clear();
        zero_levels(&[0b11, 0b0000_0000], 3, &mut out).unwrap();
        assert_eq!(out, [0, 1, 2]);
        // A header whose varint runs over two bytes: an RLE run of 200 ones (400 = 0x90 0x03).
        out.clear();
        zero_levels(&[0x90, 0x03, 1, 0b11, 0b1111_1110], 201, &mut out).unwrap();
        assert_eq!(out, [200]);
    }

    #[test]
    fn zero_levels_refuses_truncated_or_wide_runs() {
        let mut out = Vec::new();
        assert!(zero_levels(&[0b11], 8, &mut out).unwrap_err().contains("past the end"));
        assert!(zero_levels(&[10], 5, &mut out).unwrap_err().contains("past the end"));
        assert!(zero_levels(&[10, 2], 5, &mut out).unwrap_err().contains("level 2"));
    }

    /// Pages handed out from a list, as a column chunk's page reader would.
    struct FakePages(std::vec::IntoIter<Page>);
    impl Iterator for FakePages {
        type Item = parquet::errors::Result<Page>;
        fn next(&mut self) -> Option<Self::Item> {
            self.0.next().map(Ok)
        }
    }
    impl PageReader for FakePages {
        fn get_next_page(&mut self) -> parquet::errors::Result<Option<Page>> {
            Ok(self.0.next())
        }
        fn peek_next_page(&mut self) -> parquet::errors::Result<Option<parquet::column::page::PageMetadata>> {
            Ok(None)
        }
        fn skip_next_page(&mut self) -> parquet::errors::Result<()> {
            self.0.next();
            Ok(())
        }
    }

    /// 1-bit levels as one bit-packed run.
    fn bit_packed(levels: &[u8]) -> Vec<u8> {
        let groups = levels.len().div_ceil(8);
        let mut out = vec![(groups << 1 | 1) as u8];
        out.extend(levels.chunks(8).map(|c| c.iter().enumerate().fold(0u8, |b, (i, &l)| b | l << i)));
        out
    }

    fn split(values: &[i32]) -> Vec<u8> {
        (0..4).flat_map(|j| values.iter().map(move |v| v.to_le_bytes()[j])).collect()
    }

    fn v1(rep: &[u8], def: &[u8], values: Vec<u8>, encoding: Encoding) -> Page {
        let mut buf = Vec::new();
        for levels in [bit_packed(rep), bit_packed(def)] {
            buf.extend((levels.len() as u32).to_le_bytes());
            buf.extend(levels);
        }
        buf.extend(values);
        Page::DataPage {
            buf: buf.into(),
            num_values: rep.len() as u32,
            encoding,
            def_level_encoding: Encoding::RLE,
            rep_level_encoding: Encoding::RLE,
            statistics: None,
        }
    }

    fn column(pages: Vec<Page>) -> EdgeColumn {
        EdgeColumn { name: "pre_1", group: 0, pages: Box::new(FakePages(pages.into_iter())), page: None, open: None, row_starts: Vec::new(), empties: Vec::new() }
    }

    #[test]
    fn rows_go_on_across_pages_of_every_kind() {
        // Rows [1 2 3 4], [], [5 6], [7 8 9 10 11 12] over three pages: v1 split, v1 plain, v2 split.
        let (rep_c, def_c) = ([1, 1, 1, 1], [1, 1, 1, 1]);
        let (rep_c_bytes, def_c_bytes) = (bit_packed(&rep_c), bit_packed(&def_c));
        let mut buf_c = rep_c_bytes.clone();
        buf_c.extend(&def_c_bytes);
        buf_c.extend(split(&[9, 10, 11, 12]));
        let pages = vec![
            v1(&[0, 1, 1, 1, 0, 0], &[1, 1, 1, 1, 0, 1], split(&[1, 2, 3, 4, 5]), Encoding::BYTE_STREAM_SPLIT),
            v1(&[1, 0, 1], &[1, 1, 1], [6i32, 7, 8].iter().flat_map(|v| v.to_le_bytes()).collect(), Encoding::PLAIN),
            Page::DataPageV2 {
                buf: buf_c.into(),
                num_values: 4,
                encoding: Encoding::BYTE_STREAM_SPLIT,
                num_nulls: 0,
                num_rows: 0,
                def_levels_byte_len: def_c_bytes.len() as u32,
                rep_levels_byte_len: rep_c_bytes.len() as u32,
                is_compressed: false,
                statistics: None,
            },
        ];
        let mut c = column(pages);
        let list = |values: Vec<i64>| EdgeList { largest: values.iter().max().map_or(0, |&m| m as u32), values };
        assert_eq!(c.next_rows(2).unwrap(), vec![list(vec![1, 2, 3, 4]), list(vec![])]);
        assert_eq!(c.next_rows(1).unwrap(), vec![list(vec![5, 6])]);
        // The last row ends with the chunk; asking for more gives what there is.
        assert_eq!(c.next_rows(5).unwrap(), vec![list(vec![7, 8, 9, 10, 11, 12])]);
        assert_eq!(c.next_rows(1).unwrap(), Vec::<EdgeList>::new());
    }

    #[test]
    fn malformed_pages_are_refused_with_the_column() {
        let plain = |v: &[i32]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
        let err = |pages| column(pages).next_rows(3).unwrap_err();
        // A chunk whose first level is not a row start.
        let e = err(vec![v1(&[1, 1], &[1, 1], plain(&[1, 2]), Encoding::PLAIN)]);
        assert!(e.contains("column `pre_1`, row group 0") && e.contains("does not start a row"), "{e}");
        // An empty list (definition level 0) inside a row with values.
        let e = err(vec![v1(&[0, 1], &[1, 0], plain(&[1]), Encoding::PLAIN)]);
        assert!(e.contains("an empty list with values"), "{e}");
        // Value bytes that do not match the levels.
        let e = err(vec![v1(&[0, 1], &[1, 1], plain(&[1]), Encoding::PLAIN)]);
        assert!(e.contains("4 value bytes for 2 values"), "{e}");
        let e = err(vec![v1(&[0], &[1], plain(&[1]), Encoding::DELTA_BINARY_PACKED)]);
        assert!(e.contains("expected PLAIN or BYTE_STREAM_SPLIT"), "{e}");
    }

    #[test]
    fn values_are_unsplit_and_widened() {
        // Three values 1, 258, -1 as BYTE_STREAM_SPLIT: streams of byte 0, 1, 2, 3.
        let split = [1, 2, 0xff, 0, 1, 0xff, 0, 0, 0xff, 0, 0, 0xff];
        let mut row = vec![7];
        assert_eq!(push_values(&mut row, &split, 3, true, 1, 2), u32::MAX);
        assert_eq!(row, [7, 258, -1]);
        assert_eq!(push_values(&mut row, &split, 3, true, 0, 2), 258);
        let plain: Vec<u8> = [1i32, 258, -1].iter().flat_map(|v| v.to_le_bytes()).collect();
        let mut row = Vec::new();
        assert_eq!(push_values(&mut row, &plain, 3, false, 0, 2), 258);
        assert_eq!(row, [1, 258]);
    }
}
