/// @file image.hpp
/// Test support: PNG files read with libpng and animated GIFs with giflib (frames composited as
/// a viewer shows them), to check plots and pictures by their size and pixels. Header-only.
#pragma once

#include <gif_lib.h>
#include <png.h>

#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <stdexcept>
#include <string>
#include <vector>

namespace smarttaxi::test {

/// An RGB picture, row-major, 3 bytes a pixel.
struct Rgb {
  int width = 0;
  int height = 0;
  std::vector<std::uint8_t> px;
  /// The pixel at (x, y) as 0xRRGGBB.
  std::uint32_t at(int x, int y) const {
    const std::size_t i = (static_cast<std::size_t>(y) * static_cast<std::size_t>(width) + static_cast<std::size_t>(x)) * 3;
    return (std::uint32_t{px[i]} << 16) | (std::uint32_t{px[i + 1]} << 8) | px[i + 2];
  }
  /// Pixels within `tol` of `rgb` in every channel.
  std::size_t count(std::uint32_t rgb, int tol = 0) const {
    std::size_t n = 0;
    const int r = static_cast<int>(rgb >> 16), g = static_cast<int>((rgb >> 8) & 0xff), b = static_cast<int>(rgb & 0xff);
    for (std::size_t i = 0; i + 2 < px.size(); i += 3) {
      n += std::abs(px[i] - r) <= tol && std::abs(px[i + 1] - g) <= tol && std::abs(px[i + 2] - b) <= tol ? 1 : 0;
    }
    return n;
  }
  /// Pixels that are not `rgb`.
  std::size_t count_not(std::uint32_t rgb) const { return static_cast<std::size_t>(width) * static_cast<std::size_t>(height) - count(rgb); }
};

/// Reads a PNG (any colour type) as RGB on white. Throws std::runtime_error if it is not one.
inline Rgb read_png(const std::string& path) {
  png_image img{};
  img.version = PNG_IMAGE_VERSION;
  if (!png_image_begin_read_from_file(&img, path.c_str())) throw std::runtime_error(path + ": not a PNG: " + img.message);
  img.format = PNG_FORMAT_RGB;
  Rgb out;
  out.width = static_cast<int>(img.width);
  out.height = static_cast<int>(img.height);
  out.px.resize(PNG_IMAGE_SIZE(img));
  png_color white{255, 255, 255};
  if (!png_image_finish_read(&img, &white, out.px.data(), 0, nullptr)) {
    png_image_free(&img);
    throw std::runtime_error(path + ": damaged PNG: " + img.message);
  }
  return out;
}

/// The frames of an animated GIF as shown one after the other: each frame drawn over the last
/// (its transparent pixels keep what was there; disposal "restore to background" honoured).
/// Keeps the first `keep` frames only (a long GIF holds hundreds of them).
inline std::vector<Rgb> read_gif_frames(const std::string& path, std::size_t keep = 64) {
  int err = 0;
  GifFileType* gif = DGifOpenFileName(path.c_str(), &err);
  if (gif == nullptr) throw std::runtime_error(path + ": not a GIF");
  if (DGifSlurp(gif) != GIF_OK) {
    DGifCloseFile(gif, &err);
    throw std::runtime_error(path + ": damaged GIF");
  }
  Rgb canvas;
  canvas.width = gif->SWidth;
  canvas.height = gif->SHeight;
  canvas.px.assign(static_cast<std::size_t>(canvas.width) * static_cast<std::size_t>(canvas.height) * 3, 255);
  std::vector<Rgb> frames;
  for (int i = 0; i < gif->ImageCount && frames.size() < keep; ++i) {
    const SavedImage& im = gif->SavedImages[i];
    GraphicsControlBlock gcb{};
    gcb.TransparentColor = NO_TRANSPARENT_COLOR;
    DGifSavedExtensionToGCB(gif, i, &gcb);
    const ColorMapObject* map = im.ImageDesc.ColorMap ? im.ImageDesc.ColorMap : gif->SColorMap;
    if (map == nullptr) throw std::runtime_error(path + ": a frame without a colour map");
    const Rgb before = canvas;
    for (int y = 0; y < im.ImageDesc.Height; ++y) {
      for (int x = 0; x < im.ImageDesc.Width; ++x) {
        const int c = im.RasterBits[static_cast<std::size_t>(y) * static_cast<std::size_t>(im.ImageDesc.Width) + static_cast<std::size_t>(x)];
        if (c == gcb.TransparentColor || c >= map->ColorCount) continue;
        const int cx = im.ImageDesc.Left + x, cy = im.ImageDesc.Top + y;
        if (cx >= canvas.width || cy >= canvas.height) continue;
        const std::size_t k = (static_cast<std::size_t>(cy) * static_cast<std::size_t>(canvas.width) + static_cast<std::size_t>(cx)) * 3;
        canvas.px[k] = map->Colors[c].Red;
        canvas.px[k + 1] = map->Colors[c].Green;
        canvas.px[k + 2] = map->Colors[c].Blue;
      }
    }
    frames.push_back(canvas);
    if (gcb.DisposalMode == DISPOSE_PREVIOUS) canvas = before;
  }
  DGifCloseFile(gif, &err);
  return frames;
}

}  // namespace smarttaxi::test

namespace smarttaxi::test {

/// The number of frames of a GIF (without decoding them into pictures).
inline int gif_frame_count(const std::string& path) {
  int err = 0;
  GifFileType* gif = DGifOpenFileName(path.c_str(), &err);
  if (gif == nullptr) throw std::runtime_error(path + ": not a GIF");
  const int ok = DGifSlurp(gif);
  const int n = gif->ImageCount;
  DGifCloseFile(gif, &err);
  if (ok != GIF_OK) throw std::runtime_error(path + ": damaged GIF");
  return n;
}

/// The most frequent non-zero number, over the rows of `img`, of runs of at least `min_run`
/// pixels of one colour that is neither white nor grey: a heatmap's columns (the rows through
/// a cell's label split it, but they are few).
inline int columns_of_cells(const Rgb& img, int min_run) {
  std::vector<int> freq(64, 0);
  for (int y = 0; y < img.height; ++y) {
    int runs = 0, len = 0;
    std::uint32_t last = 0xffffffff;
    for (int x = 0; x <= img.width; ++x) {
      const std::uint32_t c = x < img.width ? img.at(x, y) : 0xfffffffe;
      if (c == last) {
        ++len;
        continue;
      }
      const int r = static_cast<int>(last >> 16), g = static_cast<int>((last >> 8) & 0xff), b = static_cast<int>(last & 0xff);
      const bool grey = last <= 0xffffff && std::abs(r - g) < 8 && std::abs(g - b) < 8;
      if (last <= 0xffffff && !grey && len >= min_run) ++runs;
      last = c;
      len = 1;
    }
    if (runs > 0 && runs < 64) ++freq[static_cast<std::size_t>(runs)];
  }
  return static_cast<int>(std::max_element(freq.begin(), freq.end()) - freq.begin());
}

}  // namespace smarttaxi::test
