//! The lane half of the model inputs (the 16 edge lists, `vector_features` and
//! `vector_position`) read straight from a scene shard's Parquet pages, for `htkit eval`.
//!
//! These columns are most of a shard's values (about 33,000 per scene of the shared data).
//! Through Arrow each page's levels are expanded into level arrays and rebuilt into (nested)
//! list arrays, and the values are copied out (and the edges widened to int64) afterwards.
//! Here the levels are scanned a run or a group of eight at a time for the row starts, item
//! starts and empty lists, and the values are un-split (or read, when PLAIN) straight into
//! each row's list. This covers the pages htkit writes and the plain forms other writers use:
//! data pages v1 or v2, RLE levels, PLAIN or BYTE_STREAM_SPLIT values, any codec. A file
//! laid out otherwise (dictionary- or delta-encoded, nullable lists: a shard rewritten by
//! another tool) is read through Arrow instead; [`LanePages::open`] tells which.

use parquet::basic::{Encoding, Type as PhysicalType};
use parquet::column::page::{Page, PageReader};
use parquet::file::reader::{FileReader, SerializedFileReader};
use std::fs::File;
use std::path::Path;

use crate::error::{Error, Result};
use crate::scene::RELATION_NAMES;

/// One list column's values in one row, and the largest of them as read when they are
/// indices (a negative one counts as 2^31 or more), so that the range check needs no second
/// pass; 0 for floats.
#[derive(Debug, Default, Clone, PartialEq)]
pub struct ListRow<T> {
    pub values: Vec<T>,
    pub largest: u32,
    /// Levels read so far (items × their size).
    levels: usize,
}

/// An edge list: flat (u, v) pairs as int64, as the model contract takes them.
pub type EdgeList = ListRow<i64>;

/// The lane columns of one scene as read from the pages.
#[derive(Debug, Default, Clone, PartialEq)]
pub struct LaneRow {
    /// vector_position, [V × 2].
    pub positions: Vec<f32>,
    /// vector_features, [V × 6].
    pub features: Vec<f32>,
    /// The 16 relations in [`RELATION_NAMES`] order.
    pub edges: Vec<EdgeList>,
}

/// Reads the lane columns of a scene shard, in row order, a few rows at a time.
pub struct LanePages {
    file: SerializedFileReader<File>,
    /// Leaf column index of vector_position, vector_features, then each relation.
    leaves: Vec<usize>,
    /// Next row group to open.
    next_group: usize,
    /// Rows of the open row group not read yet.
    rows_left: usize,
    columns: Option<GroupColumns>,
}

/// The lane columns' pages in the open row group.
struct GroupColumns {
    positions: ListColumn<f32>,
    features: ListColumn<f32>,
    edges: Vec<ListColumn<i64>>,
}

/// The lane columns: name, scalars per item (1: a flat list).
const LANE_COLUMNS: [(&str, usize); 2] = [("vector_position", 2), ("vector_features", 6)];

impl LanePages {
    /// Opens a scene shard's lane columns; `Ok(None)` when they are not in a form read here
    /// (then read them through Arrow).
    pub fn open(path: &Path) -> Result<Option<LanePages>> {
        let file = File::open(path).map_err(|e| Error::data(format!("cannot open: {e}")))?;
        let file = SerializedFileReader::new(file).map_err(|e| Error::data(format!("not a readable Parquet file: {e}")))?;
        let meta = file.metadata();
        let schema = meta.file_metadata().schema_descr();
        let wanted = LANE_COLUMNS.iter().map(|&(n, _)| (n, PhysicalType::FLOAT, 2)).chain(RELATION_NAMES.iter().map(|&n| (n, PhysicalType::INT32, 1)));
        let mut leaves = Vec::with_capacity(LANE_COLUMNS.len() + RELATION_NAMES.len());
        for (name, physical, depth) in wanted {
            let leaf = (0..schema.num_columns()).find(|&i| schema.column(i).path().parts().first().map(String::as_str) == Some(name));
            let Some(leaf) = leaf else { return Ok(None) };
            let c = schema.column(leaf);
            // Non-null lists of non-null values: one repetition and one definition level per
            // list level (`name.list.item`, `name.list.item.list.item`).
            if c.path().parts().len() != 1 + 2 * depth || c.physical_type() != physical || c.max_rep_level() != depth as i16 || c.max_def_level() != depth as i16 {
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
        Ok(Some(LanePages { file, leaves, next_group: 0, rows_left: 0, columns: None }))
    }

    /// The lane columns of the next `n` rows.
    pub fn next_rows(&mut self, n: usize) -> Result<Vec<LaneRow>> {
        let mut out: Vec<LaneRow> = (0..n).map(|_| LaneRow { edges: Vec::with_capacity(RELATION_NAMES.len()), ..LaneRow::default() }).collect();
        let mut done = 0;
        while done < n {
            if self.rows_left == 0 {
                self.open_group(n - done)?;
            }
            let k = self.rows_left.min(n - done);
            let rows = &mut out[done..done + k];
            let Some(columns) = self.columns.as_mut() else { return Err(Error::data("no row group open")) };
            for (row, list) in rows.iter_mut().zip(columns.positions.next_exactly(k)?) {
                row.positions = list.values;
            }
            for (row, list) in rows.iter_mut().zip(columns.features.next_exactly(k)?) {
                row.features = list.values;
            }
            for column in &mut columns.edges {
                for (row, list) in rows.iter_mut().zip(column.next_exactly(k)?) {
                    row.edges.push(list);
                }
            }
            self.rows_left -= k;
            done += k;
        }
        Ok(out)
    }

    fn open_group(&mut self, wanted: usize) -> Result<()> {
        let g = self.next_group;
        if g >= self.file.num_row_groups() {
            return Err(Error::data(format!("{wanted} more rows asked for than the file has")));
        }
        let group = self.file.get_row_group(g).map_err(|e| Error::data(format!("row group {g}: {e}")))?;
        // The page reader of lane column `i` (in the order of `leaves`), and where it is.
        let column = |i: usize, (name, item): (&'static str, usize)| -> Result<(Where, Box<dyn PageReader>)> {
            let pages = group.get_column_page_reader(self.leaves[i]).map_err(|e| Error::data(format!("column `{name}`, row group {g}: {e}")))?;
            Ok((Where { name, group: g, item }, pages))
        };
        let [positions, features] = [0, 1].map(|i| column(i, LANE_COLUMNS[i]));
        let edges = RELATION_NAMES.iter().enumerate().map(|(k, &name)| column(LANE_COLUMNS.len() + k, (name, 1)));
        self.columns = Some(GroupColumns {
            positions: ListColumn::new_at(positions?),
            features: ListColumn::new_at(features?),
            edges: edges.map(|c| c.map(ListColumn::new_at)).collect::<Result<_, _>>()?,
        });
        self.rows_left = usize::try_from(group.metadata().num_rows()).map_err(|_| Error::data(format!("row group {g}: negative row count")))?;
        self.next_group += 1;
        Ok(())
    }
}

/// What a column's Parquet values become.
trait Scalar: Copy + Default {
    /// Appends the values given as little-endian byte quads and gives the largest of them as
    /// u32 (0 where that means nothing).
    fn extend_from(out: &mut Vec<Self>, quads: impl Iterator<Item = [u8; 4]> + Clone) -> u32;
}

/// Appends values `from..from + count` of a page's `num_values` 4-byte values, PLAIN or
/// BYTE_STREAM_SPLIT (byte j of every value in stream j), and gives their largest as
/// [`Scalar::extend_from`] does.
fn extend<T: Scalar>(out: &mut Vec<T>, values: &[u8], num_values: usize, split: bool, from: usize, count: usize) -> u32 {
    if split {
        let stream = |j: usize| &values[j * num_values + from..j * num_values + from + count];
        let (b0, b1, b2, b3) = (stream(0), stream(1), stream(2), stream(3));
        T::extend_from(out, b0.iter().zip(b1).zip(b2).zip(b3).map(|(((&a, &b), &c), &d)| [a, b, c, d]))
    } else {
        T::extend_from(out, values[4 * from..4 * (from + count)].chunks_exact(4).map(|x| [x[0], x[1], x[2], x[3]]))
    }
}

/// int32 indices, widened to int64. Two plain passes, each of which vectorises (a 64-bit
/// maximum does not, on baseline x86-64).
impl Scalar for i64 {
    fn extend_from(out: &mut Vec<i64>, quads: impl Iterator<Item = [u8; 4]> + Clone) -> u32 {
        out.extend(quads.clone().map(|q| i32::from_le_bytes(q) as i64));
        quads.fold(0, |m, q| m.max(u32::from_le_bytes(q)))
    }
}

impl Scalar for f32 {
    fn extend_from(out: &mut Vec<f32>, quads: impl Iterator<Item = [u8; 4]> + Clone) -> u32 {
        out.extend(quads.map(f32::from_le_bytes));
        0
    }
}

/// One list column's pages in one row group: a list per row of items of `item` values each
/// (1: a flat list, one list level; more: a list of fixed-size lists, two list levels).
struct ListColumn<T> {
    at: Where,
    pages: Box<dyn PageReader>,
    page: Option<PageState>,
    /// The row being read: opened at its first level, closed at the next row's first level
    /// (a row may go on into the next page) or at the end of the column chunk.
    open: Option<ListRow<T>>,
    /// Level positions in the current page where a row starts (repetition level 0).
    row_starts: Vec<u32>,
    /// Level positions in the current page where an item starts (repetition level 0 or 1;
    /// lists of fixed-size lists only).
    item_starts: Vec<u32>,
    /// Level positions in the current page of empty rows (definition level 0).
    empties: Vec<u32>,
    /// Scratch: level positions in the current page without a value.
    scratch: Vec<u32>,
}

/// A column in a row group, and the size of its items.
#[derive(Debug, Clone, Copy)]
struct Where {
    name: &'static str,
    group: usize,
    item: usize,
}

impl Where {
    fn err(&self, what: impl std::fmt::Display) -> Error {
        Error::data(format!("column `{}`, row group {}: {what}", self.name, self.group))
    }

    /// A finished row, checked to end with a whole item.
    fn close<T>(&self, row: ListRow<T>) -> Result<ListRow<T>> {
        if row.levels % self.item != 0 {
            return Err(self.err(format!("a row of {} values, not items of {}", row.values.len(), self.item)));
        }
        Ok(row)
    }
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
    next_item: usize,
    next_empty: usize,
}

impl<T: Scalar> ListColumn<T> {
    fn new_at((at, pages): (Where, Box<dyn PageReader>)) -> Self {
        ListColumn { at, pages, page: None, open: None, row_starts: Vec::new(), item_starts: Vec::new(), empties: Vec::new(), scratch: Vec::new() }
    }

    /// Exactly `n` rows (the caller knows the row group has them).
    fn next_exactly(&mut self, n: usize) -> Result<Vec<ListRow<T>>> {
        let rows = self.next_rows(n)?;
        if rows.len() != n {
            return Err(self.at.err(format!("the row group ends after {} more rows, {n} expected", rows.len())));
        }
        Ok(rows)
    }

    /// Up to `n` complete rows; fewer only at the end of the column chunk.
    fn next_rows(&mut self, n: usize) -> Result<Vec<ListRow<T>>> {
        let at = self.at;
        let mut rows = Vec::with_capacity(n);
        while rows.len() < n {
            if self.page.as_ref().is_none_or(|p| p.level == p.num_levels) {
                match self.pages.next() {
                    Some(page) => {
                        let page = page.map_err(|e| at.err(e))?;
                        self.load(page)?;
                        continue;
                    }
                    None => match self.open.take() {
                        Some(row) => {
                            rows.push(at.close(row)?);
                            continue;
                        }
                        None => break,
                    },
                }
            }
            let Some(st) = self.page.as_mut() else { break };
            if self.row_starts.get(st.next_start).is_some_and(|&s| s as usize == st.level) {
                if let Some(row) = self.open.take() {
                    rows.push(at.close(row)?);
                    if rows.len() == n {
                        break;
                    }
                }
                self.open = Some(ListRow { values: Vec::new(), largest: 0, levels: 0 });
                st.next_start += 1;
            }
            // Levels st.level..end belong to the open row.
            let end = self.row_starts.get(st.next_start).map_or(st.num_levels, |&s| s as usize);
            let mut empty = 0;
            while self.empties.get(st.next_empty).is_some_and(|&e| (e as usize) < end) {
                st.next_empty += 1;
                empty += 1;
            }
            let item = at.item;
            let Some(row) = self.open.as_mut() else {
                return Err(at.err("the first page does not start a row"));
            };
            if empty > 0 && (empty != 1 || end - st.level != 1 || row.levels != 0) {
                return Err(at.err("an empty list with values"));
            }
            if item > 1 {
                // Item starts exactly every `item` levels from the row's start.
                let mut starts = 0;
                while let Some(&p) = self.item_starts.get(st.next_item).filter(|&&p| (p as usize) < end) {
                    if empty == 0 && (row.levels + p as usize - st.level) % item != 0 {
                        return Err(at.err(format!("an item that is not {item} values long")));
                    }
                    st.next_item += 1;
                    starts += 1;
                }
                let expected = if empty > 0 { 1 } else { (row.levels + end - st.level).div_ceil(item) - row.levels.div_ceil(item) };
                if starts != expected {
                    return Err(at.err(format!("an item that is not {item} values long")));
                }
            }
            let count = end - st.level - empty;
            let buf = page_buffer(&st.page).get(st.values_at..).unwrap_or_default();
            let largest = extend(&mut row.values, buf, st.num_values, st.split, st.value, count);
            row.largest = row.largest.max(largest);
            row.levels += count;
            st.value += count;
            st.level = end;
        }
        Ok(rows)
    }

    /// Decodes a data page's levels into row starts, item starts and empty rows.
    fn load(&mut self, page: Page) -> Result<()> {
        let (num_levels, encoding, rep, def, values_at) = match &page {
            Page::DataPage { buf, num_values, encoding, def_level_encoding, rep_level_encoding, .. } => {
                if *def_level_encoding != Encoding::RLE || *rep_level_encoding != Encoding::RLE {
                    return Err(self.at.err(format!("levels encoded {rep_level_encoding} / {def_level_encoding}, expected RLE")));
                }
                let rep = length_prefixed(buf, 0).ok_or_else(|| self.at.err("repetition levels past the page end"))?;
                let def = length_prefixed(buf, rep.end).ok_or_else(|| self.at.err("definition levels past the page end"))?;
                (*num_values as usize, *encoding, rep.start..rep.end, def.start..def.end, def.end)
            }
            Page::DataPageV2 { buf, num_values, encoding, def_levels_byte_len, rep_levels_byte_len, .. } => {
                let (r, d) = (*rep_levels_byte_len as usize, *def_levels_byte_len as usize);
                if r + d > buf.len() {
                    return Err(self.at.err("levels past the page end"));
                }
                (*num_values as usize, *encoding, 0..r, r..r + d, r + d)
            }
            Page::DictionaryPage { .. } => return Err(self.at.err("a dictionary page (the file's metadata named none)")),
        };
        let split = match encoding {
            Encoding::BYTE_STREAM_SPLIT => true,
            Encoding::PLAIN => false,
            other => return Err(self.at.err(format!("values encoded {other}, expected PLAIN or BYTE_STREAM_SPLIT"))),
        };
        let buf = page_buffer(&page);
        // One list level (max level 1, 1-bit levels) or two (max level 2, 2-bit levels).
        let width = if self.at.item > 1 { 2 } else { 1 };
        for v in [&mut self.row_starts, &mut self.item_starts, &mut self.empties, &mut self.scratch] {
            v.clear();
        }
        let at = self.at;
        let levels = |data: &[u8], below: u8, out: &mut Vec<u32>, what: &str| {
            levels_below(data, width, num_levels, below, out).map_err(|e| at.err(format!("{what} levels: {e}")))
        };
        levels(&buf[rep.clone()], 1, &mut self.row_starts, "repetition")?;
        levels(&buf[def.clone()], 1, &mut self.empties, "definition")?;
        if width == 2 {
            levels(&buf[rep], 2, &mut self.item_starts, "repetition")?;
            levels(&buf[def], 2, &mut self.scratch, "definition")?;
            if self.scratch.len() != self.empties.len() {
                return Err(self.at.err("an empty item (definition level 1)"));
            }
        }
        let num_values = num_levels - self.empties.len();
        if buf.len() - values_at != 4 * num_values {
            return Err(self.at.err(format!("{} value bytes for {num_values} values", buf.len() - values_at)));
        }
        self.page = Some(PageState { page, values_at, num_levels, num_values, split, level: 0, value: 0, next_start: 0, next_item: 0, next_empty: 0 });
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

/// Positions of the levels below `below` among the first `n` levels of an RLE / bit-packed
/// hybrid run of `width`-bit levels (1 or 2: lists one or two levels deep).
pub(crate) fn levels_below(data: &[u8], width: u32, n: usize, below: u8, out: &mut Vec<u32>) -> Result<()> {
    if !(1..=2).contains(&width) {
        return Err(Error::data(format!("{width}-bit levels")));
    }
    let (mut at, mut i) = (0usize, 0usize);
    while i < n {
        let header = uleb128(data, &mut at).ok_or_else(|| Error::data("a run header past the end"))?;
        let count = usize::try_from(header >> 1).map_err(|_| Error::data("a run too long"))?;
        if header & 1 == 0 {
            // RLE run: `count` copies of one value, in one byte.
            let value = *data.get(at).ok_or_else(|| Error::data("an RLE run's value past the end"))?;
            at += 1;
            if value >> width != 0 {
                return Err(Error::data(format!("level {value} in a {width}-bit run")));
            }
            let count = count.min(n - i);
            if value < below {
                out.extend(i as u32..(i + count) as u32);
            }
            i += count;
        } else {
            // Bit-packed: `count` groups of 8 levels in `width` bytes each, lowest bits first.
            let bytes = data.get(at..at + count * width as usize).ok_or_else(|| Error::data("bit-packed levels past the end"))?;
            at += count * width as usize;
            for (g, group) in bytes.chunks_exact(width as usize).enumerate() {
                // A mask with bit `width * k` set where level k is below `below`.
                let mask = if width == 1 {
                    let word = u16::from(group[0]);
                    if below >= 2 { 0xff } else { !word & 0xff }
                } else {
                    let word = u16::from_le_bytes([group[0], group[1]]);
                    let (lo, hi) = (word & 0x5555, (word >> 1) & 0x5555);
                    match below {
                        0 => 0,
                        1 => !(lo | hi) & 0x5555,
                        2 => !hi & 0x5555,
                        3 => !(lo & hi) & 0x5555,
                        _ => 0x5555,
                    }
                };
                let mut m = mask;
                while m != 0 {
                    let p = i + 8 * g + (m.trailing_zeros() / width) as usize;
                    if p < n {
                        out.push(p as u32);
                    }
                    m &= m - 1;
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

    fn below(data: &[u8], width: u32, n: usize, below: u8) -> Result<Vec<u32>> {
        let mut out = Vec::new();
        levels_below(data, width, n, below, &mut out).map(|_| out)
    }

    #[test]
    fn one_bit_levels_of_rle_and_bit_packed_runs() {
        // Bit-packed group of 8 (header 0b11): levels 0,1,1,0,1,1,1,1 = 0b1111_0110;
        // then an RLE run of 5 ones (header 5 << 1 = 10), then an RLE run of 3 zeros.
        let data = [0b11, 0b1111_0110, 10, 1, 6, 0];
        assert_eq!(below(&data, 1, 16, 1).unwrap(), [0, 3, 13, 14, 15]);
        assert_eq!(below(&data, 1, 16, 2).unwrap(), (0..16).collect::<Vec<u32>>());
        // Only the first n levels count (bit-packed groups pad to 8).
        assert_eq!(below(&[0b11, 0b0000_0000], 1, 3, 1).unwrap(), [0, 1, 2]);
        // A header whose varint runs over two bytes: an RLE run of 200 ones (400 = 0x90 0x03).
        assert_eq!(below(&[0x90, 0x03, 1, 0b11, 0b1111_1110], 1, 201, 1).unwrap(), [200]);
    }

    #[test]
    fn two_bit_levels_of_rle_and_bit_packed_runs() {
        // Levels 0 2 2 1 2 2 3 1 bit-packed, 2 bits each, lowest first: 0b10_10_00_00... as two
        // bytes: [0, 2, 2, 1] = 0b01_10_10_00, [2, 2, 3, 1] = 0b01_11_10_10; then 3 twos (RLE).
        let data = [0b11, 0b0110_1000, 0b0111_1010, 6, 2];
        assert_eq!(below(&data, 2, 11, 1).unwrap(), [0]);
        assert_eq!(below(&data, 2, 11, 2).unwrap(), [0, 3, 7]);
        assert_eq!(below(&data, 2, 11, 3).unwrap(), [0, 1, 2, 3, 4, 5, 7, 8, 9, 10]);
    }

    #[test]
    fn levels_refuse_truncated_or_wide_runs() {
        assert!(below(&[0b11], 1, 8, 1).unwrap_err().to_string().contains("past the end"));
        assert!(below(&[0b11, 0], 2, 8, 1).unwrap_err().to_string().contains("past the end"));
        assert!(below(&[10], 1, 5, 1).unwrap_err().to_string().contains("past the end"));
        assert!(below(&[10, 2], 1, 5, 1).unwrap_err().to_string().contains("level 2 in a 1-bit run"));
        assert!(below(&[10, 4], 2, 5, 1).unwrap_err().to_string().contains("level 4 in a 2-bit run"));
        assert!(below(&[10, 0], 3, 5, 1).unwrap_err().to_string().contains("3-bit"));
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

    /// Levels of `width` bits as one bit-packed run.
    fn bit_packed(levels: &[u8], width: usize) -> Vec<u8> {
        let groups = levels.len().div_ceil(8);
        let mut out = vec![(groups << 1 | 1) as u8];
        for c in levels.chunks(8) {
            let word = c.iter().enumerate().fold(0u16, |w, (i, &l)| w | u16::from(l) << (i * width));
            out.extend(&word.to_le_bytes()[..width]);
        }
        out
    }

    fn split(values: &[i32]) -> Vec<u8> {
        (0..4).flat_map(|j| values.iter().map(move |v| v.to_le_bytes()[j])).collect()
    }

    fn plain(values: &[i32]) -> Vec<u8> {
        values.iter().flat_map(|x| x.to_le_bytes()).collect()
    }

    fn v1(rep: &[u8], def: &[u8], values: Vec<u8>, encoding: Encoding, width: usize) -> Page {
        let mut buf = Vec::new();
        for levels in [bit_packed(rep, width), bit_packed(def, width)] {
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

    fn column<T: Scalar>(pages: Vec<Page>, item: usize) -> ListColumn<T> {
        ListColumn::new_at((Where { name: "pre_1", group: 0, item }, Box::new(FakePages(pages.into_iter()))))
    }

    fn list(values: Vec<i64>) -> EdgeList {
        EdgeList { largest: values.iter().max().map_or(0, |&m| m as u32), levels: values.len(), values }
    }

    #[test]
    fn rows_go_on_across_pages_of_every_kind() {
        // Rows [1 2 3 4], [], [5 6], [7 8 9 10 11 12] over three pages: v1 split, v1 plain, v2 split.
        let (rep_c, def_c) = (bit_packed(&[1, 1, 1, 1], 1), bit_packed(&[1, 1, 1, 1], 1));
        let mut buf_c = rep_c.clone();
        buf_c.extend(&def_c);
        buf_c.extend(split(&[9, 10, 11, 12]));
        let pages = vec![
            v1(&[0, 1, 1, 1, 0, 0], &[1, 1, 1, 1, 0, 1], split(&[1, 2, 3, 4, 5]), Encoding::BYTE_STREAM_SPLIT, 1),
            v1(&[1, 0, 1], &[1, 1, 1], plain(&[6, 7, 8]), Encoding::PLAIN, 1),
            Page::DataPageV2 {
                buf: buf_c.into(),
                num_values: 4,
                encoding: Encoding::BYTE_STREAM_SPLIT,
                num_nulls: 0,
                num_rows: 0,
                def_levels_byte_len: def_c.len() as u32,
                rep_levels_byte_len: rep_c.len() as u32,
                is_compressed: false,
                statistics: None,
            },
        ];
        let mut c = column::<i64>(pages, 1);
        assert_eq!(c.next_rows(2).unwrap(), vec![list(vec![1, 2, 3, 4]), list(vec![])]);
        assert_eq!(c.next_rows(1).unwrap(), vec![list(vec![5, 6])]);
        // The last row ends with the chunk; asking for more gives what there is.
        assert_eq!(c.next_rows(5).unwrap(), vec![list(vec![7, 8, 9, 10, 11, 12])]);
        assert_eq!(c.next_rows(1).unwrap(), Vec::<EdgeList>::new());
    }

    #[test]
    fn lists_of_pairs_go_on_across_pages() {
        // Rows of (x, y) items: [(1, 2), (3, 4)], [], [(5, 6)]; the second item and the third
        // row's item are cut by page ends. Repetition 0 starts a row, 1 an item, 2 goes on.
        let f = |v: &[f32]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
        let pages = vec![
            v1(&[0, 2, 1], &[2, 2, 2], f(&[1.0, 2.0, 3.0]), Encoding::PLAIN, 2),
            v1(&[2, 0, 0], &[2, 0, 2], f(&[4.0, 5.0]), Encoding::PLAIN, 2),
            v1(&[2], &[2], f(&[6.0]), Encoding::PLAIN, 2),
        ];
        let mut c = column::<f32>(pages, 2);
        let rows: Vec<Vec<f32>> = c.next_rows(3).unwrap().into_iter().map(|r| r.values).collect();
        assert_eq!(rows, vec![vec![1.0, 2.0, 3.0, 4.0], vec![], vec![5.0, 6.0]]);
    }

    #[test]
    fn malformed_pages_are_refused_with_the_column() {
        let err = |pages, item| column::<i64>(pages, item).next_rows(3).unwrap_err().to_string();
        // A chunk whose first level is not a row start.
        let e = err(vec![v1(&[1, 1], &[1, 1], plain(&[1, 2]), Encoding::PLAIN, 1)], 1);
        assert!(e.contains("column `pre_1`, row group 0") && e.contains("does not start a row"), "{e}");
        // An empty list (definition level 0) inside a row with values.
        let e = err(vec![v1(&[0, 1], &[1, 0], plain(&[1]), Encoding::PLAIN, 1)], 1);
        assert!(e.contains("an empty list with values"), "{e}");
        // Value bytes that do not match the levels.
        let e = err(vec![v1(&[0, 1], &[1, 1], plain(&[1]), Encoding::PLAIN, 1)], 1);
        assert!(e.contains("4 value bytes for 2 values"), "{e}");
        let e = err(vec![v1(&[0], &[1], plain(&[1]), Encoding::DELTA_BINARY_PACKED, 1)], 1);
        assert!(e.contains("expected PLAIN or BYTE_STREAM_SPLIT"), "{e}");
        // Items of pairs: one of three values, one of one, a row cut after one value, an empty item.
        let e = err(vec![v1(&[0, 2, 2, 1, 2], &[2; 5], plain(&[1, 2, 3, 4, 5]), Encoding::PLAIN, 2)], 2);
        assert!(e.contains("an item that is not 2 values long"), "{e}");
        let e = err(vec![v1(&[0, 1, 2], &[2; 3], plain(&[1, 2, 3]), Encoding::PLAIN, 2)], 2);
        assert!(e.contains("an item that is not 2 values long"), "{e}");
        let e = err(vec![v1(&[0, 2, 1], &[2; 3], plain(&[1, 2, 3]), Encoding::PLAIN, 2)], 2);
        assert!(e.contains("a row of 3 values, not items of 2"), "{e}");
        let e = err(vec![v1(&[0, 1, 2], &[2, 1, 2], plain(&[1, 2]), Encoding::PLAIN, 2)], 2);
        assert!(e.contains("an empty item"), "{e}");
    }

    #[test]
    fn values_are_unsplit_and_widened() {
        // Three values 1, 258, -1 as BYTE_STREAM_SPLIT: streams of byte 0, 1, 2, 3.
        let bytes = [1, 2, 0xff, 0, 1, 0xff, 0, 0, 0xff, 0, 0, 0xff];
        assert_eq!(bytes.to_vec(), split(&[1, 258, -1]));
        let mut row = vec![7];
        assert_eq!(extend::<i64>(&mut row, &bytes, 3, true, 1, 2), u32::MAX);
        assert_eq!(row, [7, 258, -1]);
        assert_eq!(extend::<i64>(&mut row, &bytes, 3, true, 0, 2), 258);
        let mut row = Vec::new();
        assert_eq!(extend::<i64>(&mut row, &plain(&[1, 258, -1]), 3, false, 0, 2), 258);
        assert_eq!(row, [1, 258]);
        let floats: Vec<u8> = [1.5f32, -2.0].iter().flat_map(|v| v.to_le_bytes()).collect();
        let mut row = Vec::new();
        extend::<f32>(&mut row, &floats, 2, false, 0, 2);
        let split_floats: Vec<u8> = (0..4).flat_map(|j| [1.5f32, -2.0].map(|v| v.to_le_bytes()[j])).collect();
        extend::<f32>(&mut row, &split_floats, 2, true, 1, 1);
        assert_eq!(row, [1.5, -2.0, -2.0]);
    }
}
