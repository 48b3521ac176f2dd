//! A growable buffer aligned to 64 bytes (a cache line). The default allocator aligns
//! large `Vec<f32>`s to 16 bytes, which costs 1.45–1.7× on out-of-cache batch loops.

use std::ops::{Deref, DerefMut};

#[derive(Clone, Copy)]
#[repr(C)]
#[repr(align(64))]
struct Line([u8; 64]);

/// A fixed-length, zero-initialised, 64-byte-aligned array of `T`.
pub struct AlignedVec<T: Copy + Default> {
    lines: Vec<Line>,
    len: usize,
    _marker: std::marker::PhantomData<T>,
}

impl<T: Copy + Default> AlignedVec<T> {
    /// `len` elements of `T::default()`.
    pub fn new(len: usize) -> Self {
        assert!(
            std::mem::align_of::<T>() <= 64,
            "alignment above a cache line"
        );
        let bytes = len * std::mem::size_of::<T>();
        let mut v = Self {
            lines: vec![Line([0; 64]); bytes.div_ceil(64)],
            len,
            _marker: std::marker::PhantomData,
        };
        v.fill(T::default());
        v
    }

    /// An aligned copy of `values`.
    pub fn from_slice(values: &[T]) -> Self {
        let mut v = Self::new(values.len());
        v.copy_from_slice(values);
        v
    }
}

impl<T: Copy + Default> Deref for AlignedVec<T> {
    type Target = [T];
    fn deref(&self) -> &[T] {
        // SAFETY: `lines` holds at least `len * size_of::<T>()` initialised bytes,
        // aligned to 64 ≥ align_of::<T>(); every element was written as a `T`.
        unsafe { std::slice::from_raw_parts(self.lines.as_ptr().cast::<T>(), self.len) }
    }
}

impl<T: Copy + Default> DerefMut for AlignedVec<T> {
    fn deref_mut(&mut self) -> &mut [T] {
        // SAFETY: as in `deref`, and `&mut self` makes the borrow unique.
        unsafe { std::slice::from_raw_parts_mut(self.lines.as_mut_ptr().cast::<T>(), self.len) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn is_aligned_and_sized() {
        let v = AlignedVec::<f32>::from_slice(&[1.0, 2.0, 3.0]);
        assert_eq!(v.as_ptr() as usize % 64, 0);
        assert_eq!(&v[..], &[1.0, 2.0, 3.0]);
        assert!(AlignedVec::<f64>::new(0).is_empty());
    }
}
