//! Minimal owned 8-bit greyscale image buffer shared by the vision stack and the renderer.
//! Decoding and encoding files happens at the edges (the `touchdown` binary), not here.

/// An 8-bit greyscale image, row-major, `data.len() == width * height`.
#[derive(Clone, PartialEq, Eq, Default)]
pub struct GrayImage {
    width: usize,
    height: usize,
    data: Vec<u8>,
}

/// A buffer whose length does not match its dimensions.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("image buffer of {len} bytes does not match {width}×{height}")]
pub struct ImageSizeError {
    /// Declared width.
    pub width: usize,
    /// Declared height.
    pub height: usize,
    /// Actual buffer length.
    pub len: usize,
}

impl GrayImage {
    /// A `width × height` image filled with `value`.
    pub fn new(width: usize, height: usize, value: u8) -> Self {
        Self { width, height, data: vec![value; width * height] }
    }
    /// Wraps a row-major buffer.
    pub fn from_vec(width: usize, height: usize, data: Vec<u8>) -> Result<Self, ImageSizeError> {
        if width.checked_mul(height) != Some(data.len()) {
            return Err(ImageSizeError { width, height, len: data.len() });
        }
        Ok(Self { width, height, data })
    }
    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }
    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }
    /// The pixels, row-major.
    pub fn data(&self) -> &[u8] {
        &self.data
    }
    /// The pixels, mutable.
    pub fn data_mut(&mut self) -> &mut [u8] {
        &mut self.data
    }
    /// Consumes the image into its buffer.
    pub fn into_vec(self) -> Vec<u8> {
        self.data
    }
    /// Pixel at (x, y), `None` outside the image.
    pub fn get(&self, x: usize, y: usize) -> Option<u8> {
        if x < self.width && y < self.height { self.data.get(y * self.width + x).copied() } else { None }
    }
    /// Sets pixel (x, y); ignored outside the image.
    pub fn set(&mut self, x: usize, y: usize, v: u8) {
        if x < self.width
            && y < self.height
            && let Some(p) = self.data.get_mut(y * self.width + x)
        {
            *p = v;
        }
    }
    /// Row `y`.
    pub fn row(&self, y: usize) -> &[u8] {
        let s = y * self.width;
        &self.data[s..s + self.width]
    }
    /// Resizes in place (contents unspecified afterwards), reusing the allocation when possible.
    pub fn resize(&mut self, width: usize, height: usize) {
        self.width = width;
        self.height = height;
        self.data.resize(width * height, 0);
    }
}

impl std::fmt::Debug for GrayImage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "GrayImage({}×{})", self.width, self.height)
    }
}
