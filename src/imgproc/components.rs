//! Connected components of binary images (8-connectivity) and small-component removal.

/// Labels of the 8-connected components of `mask` (`width × height`, row-major): `0` for
/// background, `1..=n` for the components in raster order of their first pixel. Returns the
/// labels and the pixel count of each component (index `label - 1`).
pub fn connected_components(mask: &[bool], width: usize, height: usize) -> (Vec<u32>, Vec<usize>) {
    assert_eq!(mask.len(), width * height, "mask size");
    let mut labels = vec![0u32; mask.len()];
    let mut sizes = Vec::new();
    let mut stack = Vec::new();
    for start in 0..mask.len() {
        if !mask[start] || labels[start] != 0 {
            continue;
        }
        let label = sizes.len() as u32 + 1;
        labels[start] = label;
        stack.push(start);
        let mut count = 0usize;
        while let Some(p) = stack.pop() {
            count += 1;
            let (x, y) = ((p % width) as isize, (p / width) as isize);
            for dy in -1..=1isize {
                for dx in -1..=1isize {
                    let (xx, yy) = (x + dx, y + dy);
                    if xx < 0 || yy < 0 || xx >= width as isize || yy >= height as isize {
                        continue;
                    }
                    let q = yy as usize * width + xx as usize;
                    if mask[q] && labels[q] == 0 {
                        labels[q] = label;
                        stack.push(q);
                    }
                }
            }
        }
        sizes.push(count);
    }
    (labels, sizes)
}

/// Removes the 8-connected foreground components of fewer than `min_pixels` pixels (MATLAB's
/// `bwareaopen(mask, min_pixels, 8)`).
pub fn remove_small_components(
    mask: &[bool],
    width: usize,
    height: usize,
    min_pixels: usize,
) -> Vec<bool> {
    let (labels, sizes) = connected_components(mask, width, height);
    labels
        .iter()
        .map(|&l| l != 0 && sizes[l as usize - 1] >= min_pixels)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn diagonal_pixels_connect_and_small_blobs_go() {
        // A diagonal line of 4 pixels (one component in 8-connectivity), a 3 x 3 block (9 px)
        // and a single pixel.
        let (w, h) = (10, 6);
        let mut m = vec![false; w * h];
        for i in 0..4 {
            m[i * w + i] = true;
        }
        for y in 0..3 {
            for x in 6..9 {
                m[y * w + x] = true;
            }
        }
        m[5 * w + 9] = true;
        let (labels, sizes) = connected_components(&m, w, h);
        assert_eq!(sizes, vec![4, 9, 1]);
        assert_eq!(labels[3 * w + 3], labels[0]);
        let kept = remove_small_components(&m, w, h, 5);
        assert_eq!(kept.iter().filter(|&&v| v).count(), 9);
        assert!(!kept[0] && kept[6]);
    }
}
