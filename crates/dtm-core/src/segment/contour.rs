//! Moore-neighbour tracing of a region's outer boundary.
//!
//! Convention (see [`crate::contour::Contour`]): the region's own boundary pixels,
//! 8-connected, ordered, closed without repeating the first pixel, starting at the
//! topmost-then-leftmost pixel, clockwise on screen (x right, y down). Tracing stops
//! when the start pixel is about to be left in the same direction as the first time
//! (Jacob's criterion), so pixels on one-pixel-wide necks appear once per pass.

use super::cleanup::BitMask;
use crate::contour::Contour;

/// The eight neighbours, clockwise on screen starting east: E, SE, S, SW, W, NW, N, NE.
pub const DIRS: [[i32; 2]; 8] = [
    [1, 0],
    [1, 1],
    [0, 1],
    [-1, 1],
    [-1, 0],
    [-1, -1],
    [0, -1],
    [1, -1],
];

/// Traces the outer boundary of the 8-connected region of `m` containing `start`,
/// which must be its topmost-then-leftmost pixel. Writes the contour into `out`
/// (cleared first). `out` stays empty when `start` is not set.
pub fn trace(m: &BitMask, start: [i32; 2], out: &mut Contour) {
    out.clear();
    if !m.get(start[0], start[1]) {
        return;
    }
    // Each boundary pixel is entered at most once per background 4-neighbour.
    let limit = 4 * (m.width() as usize * m.height() as usize) + 8;
    let mut cur = start;
    // The backtrack: the direction from `cur` to a background 4-neighbour. West of the
    // topmost-leftmost pixel is background.
    let mut back = 4usize;
    let mut first: Option<usize> = None;
    loop {
        let mut found = None;
        for k in 1..=8 {
            let d = (back + k) & 7;
            let [dx, dy] = DIRS[d];
            if m.get(cur[0] + dx, cur[1] + dy) {
                found = Some(d);
                break;
            }
        }
        let Some(d) = found else {
            // An isolated pixel.
            out.push(cur);
            return;
        };
        if cur == start {
            match first {
                Some(f) if f == d => return,
                None => first = Some(d),
                _ => {}
            }
        }
        out.push(cur);
        if out.len() > limit {
            return;
        }
        cur = [cur[0] + DIRS[d][0], cur[1] + DIRS[d][1]];
        // The last background cell examined, seen from the new pixel: always one of
        // its 4-neighbours.
        back = (d + 6 - (d & 1)) & 7;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mask(rows: &[&str]) -> BitMask {
        let h = rows.len() as u32;
        let w = rows.first().map_or(0, |r| r.len()) as u32;
        let mut m = BitMask::new(w, h);
        for (y, r) in rows.iter().enumerate() {
            for (x, c) in r.chars().enumerate() {
                m.set(x as u32, y as u32, c == '#');
            }
        }
        m
    }

    #[test]
    fn square_is_clockwise_from_top_left() {
        let m = mask(&["....", ".##.", ".##.", "...."]);
        let mut c = Contour::new();
        trace(&m, [1, 1], &mut c);
        assert_eq!(c.points(), vec![[1, 1], [2, 1], [2, 2], [1, 2]]);
    }

    #[test]
    fn single_pixel_and_pair() {
        let m = mask(&["...", ".#.", "..."]);
        let mut c = Contour::new();
        trace(&m, [1, 1], &mut c);
        assert_eq!(c.points(), vec![[1, 1]]);
        let m = mask(&["##"]);
        trace(&m, [0, 0], &mut c);
        assert_eq!(c.points(), vec![[0, 0], [1, 0]]);
        let m = mask(&["#.", ".#"]);
        trace(&m, [0, 0], &mut c);
        assert_eq!(c.points(), vec![[0, 0], [1, 1]]);
    }

    #[test]
    fn thin_line_is_walked_both_ways() {
        let m = mask(&["###"]);
        let mut c = Contour::new();
        trace(&m, [0, 0], &mut c);
        assert_eq!(c.points(), vec![[0, 0], [1, 0], [2, 0], [1, 0]]);
    }

    #[test]
    fn plus_shape_touching_the_border() {
        let m = mask(&[".#.", "###", ".#."]);
        let mut c = Contour::new();
        trace(&m, [1, 0], &mut c);
        assert_eq!(c.points(), vec![[1, 0], [2, 1], [1, 2], [0, 1]]);
    }

    #[test]
    fn l_shape_skips_inner_corner() {
        let m = mask(&["##.", "###", "###"]);
        let mut c = Contour::new();
        trace(&m, [0, 0], &mut c);
        assert_eq!(
            c.points(),
            vec![[0, 0], [1, 0], [2, 1], [2, 2], [1, 2], [0, 2], [0, 1]]
        );
    }

    #[test]
    fn not_set_gives_empty() {
        let m = mask(&[".."]);
        let mut c = Contour::from(vec![[9, 9]]);
        trace(&m, [0, 0], &mut c);
        assert!(c.is_empty());
        trace(&BitMask::new(0, 0), [0, 0], &mut c);
        assert!(c.is_empty());
    }
}
