// Image reading without OpenCV's codecs on the common path (image_io.hpp).
#include "safeland/image_io.hpp"

#include <dlfcn.h>

#include <csetjmp>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <mutex>

#include <fmt/format.h>
#include <jpeglib.h>
#include <libexif/exif-data.h>
#include <png.h>

#include "safeland/input_checks.hpp"
#include "safeland/input_files.hpp"

namespace safeland {

namespace {

thread_local const char* last_decoder = "";

// OpenCV's own side limit (CV_IO_MAX_IMAGE_WIDTH / HEIGHT), kept so the direct path refuses what
// cv::imread refuses.
constexpr std::int64_t kMaxSidePx = 1 << 20;

enum class Direct { kDone, kFallback, kFault };

std::string sizeProblem(std::int64_t width, std::int64_t height, double max_pixels) {
  if (width > kMaxSidePx || height > kMaxSidePx || static_cast<double>(width) * static_cast<double>(height) > max_pixels)
    return fmt::format("is {}x{} pixels, more than the limit of {:.0f} pixels ({} per side); not decoded", width, height,
                       max_pixels, kMaxSidePx);
  return {};
}

// ---- JPEG (libjpeg-turbo) -------------------------------------------------------------------------

struct JpegError {
  jpeg_error_mgr pub;
  std::jmp_buf jump;
  char message[JMSG_LENGTH_MAX];
  char warning[JMSG_LENGTH_MAX];  // the first warning; libjpeg goes on decoding after one
};

void jpegErrorExit(j_common_ptr cinfo) {
  auto* error = reinterpret_cast<JpegError*>(cinfo->err);
  (*cinfo->err->format_message)(cinfo, error->message);
  std::longjmp(error->jump, 1);
}

// Warnings (level < 0) are kept instead of printed: a truncated or corrupt JPEG is a fault here.
void jpegEmitMessage(j_common_ptr cinfo, int level) {
  if (level >= 0) return;  // trace messages
  auto* error = reinterpret_cast<JpegError*>(cinfo->err);
  if (error->pub.num_warnings++ == 0) (*cinfo->err->format_message)(cinfo, error->warning);
}

// The EXIF orientation in an APP1 "Exif" segment: 1 when absent; 0 when the segment cannot be read
// (then OpenCV, whose EXIF reader differs, decides).
int exifOrientation(const std::uint8_t* data, unsigned size) {
  ExifData* exif = exif_data_new();
  if (!exif) return 0;
  // Read only; libexif would otherwise "fix" the data to the specification (adding entries).
  exif_data_unset_option(exif, EXIF_DATA_OPTION_FOLLOW_SPECIFICATION);
  exif_data_load_data(exif, data, size);
  int orientation = 1;
  bool found = false;
  for (int ifd = 0; ifd < EXIF_IFD_COUNT; ++ifd) {
    ExifEntry* entry = exif_content_get_entry(exif->ifd[ifd], EXIF_TAG_ORIENTATION);
    if (!entry) continue;
    if (entry->format != EXIF_FORMAT_SHORT || entry->components < 1) {
      orientation = 0;
      break;
    }
    const int value = exif_get_short(entry->data, exif_data_get_byte_order(exif));
    if (found && value != orientation) orientation = 0;  // two IFDs disagree: let OpenCV decide
    else orientation = value;
    found = true;
  }
  const bool loaded = exif->ifd[EXIF_IFD_0] && exif->ifd[EXIF_IFD_0]->count > 0;
  exif_data_unref(exif);
  return loaded ? orientation : 0;
}

Direct decodeJpeg(const std::vector<std::uint8_t>& bytes, ImageReadMode mode, double max_pixels, cv::Mat& out,
                  std::string& problem) {
  jpeg_decompress_struct cinfo;
  JpegError error;
  error.message[0] = error.warning[0] = '\0';
  cinfo.err = jpeg_std_error(&error.pub);
  error.pub.error_exit = jpegErrorExit;
  error.pub.emit_message = jpegEmitMessage;
  jpeg_create_decompress(&cinfo);
  if (setjmp(error.jump)) {
    // OpenCV decodes with the same libjpeg and fails alike: no need to hand it over.
    jpeg_destroy_decompress(&cinfo);
    out.release();
    problem = fmt::format("cannot decode (libjpeg: {})", error.message);
    return Direct::kFault;
  }
  jpeg_mem_src(&cinfo, bytes.data(), static_cast<unsigned long>(bytes.size()));
  jpeg_save_markers(&cinfo, JPEG_APP0 + 1, 0xffff);
  jpeg_read_header(&cinfo, TRUE);
  Direct verdict = Direct::kDone;
  if (const std::string p = sizeProblem(cinfo.image_width, cinfo.image_height, max_pixels); !p.empty()) {
    problem = p;
    verdict = Direct::kFault;
  } else if (cinfo.num_components == 4) {
    verdict = Direct::kFallback;  // CMYK / YCCK: OpenCV converts it itself
  } else if (!cinfo.arith_code && !cinfo.ac_huff_tbl_ptrs[0] && !cinfo.ac_huff_tbl_ptrs[1] && !cinfo.dc_huff_tbl_ptrs[0] &&
             !cinfo.dc_huff_tbl_ptrs[1]) {
    verdict = Direct::kFallback;  // a Motion-JPEG frame without Huffman tables: OpenCV loads its own
  } else {
    for (jpeg_saved_marker_ptr m = cinfo.marker_list; m; m = m->next)
      if (m->marker == JPEG_APP0 + 1 && m->data_length >= 6 && std::memcmp(m->data, "Exif\0\0", 6) == 0 &&
          exifOrientation(m->data, m->data_length) != 1) {
        verdict = Direct::kFallback;  // OpenCV rotates or flips it (or reads an EXIF block libexif cannot)
        break;
      }
  }
  if (verdict != Direct::kDone) {
    jpeg_destroy_decompress(&cinfo);
    return verdict;
  }
  const bool color = mode == ImageReadMode::kColor;
  cinfo.out_color_space = color ? JCS_EXT_BGR : JCS_GRAYSCALE;
  jpeg_start_decompress(&cinfo);
  out.create(static_cast<int>(cinfo.output_height), static_cast<int>(cinfo.output_width), color ? CV_8UC3 : CV_8UC1);
  while (cinfo.output_scanline < cinfo.output_height) {
    JSAMPROW row = out.ptr<JSAMPLE>(static_cast<int>(cinfo.output_scanline));
    jpeg_read_scanlines(&cinfo, &row, 1);
  }
  jpeg_finish_decompress(&cinfo);
  const long warnings = error.pub.num_warnings;
  jpeg_destroy_decompress(&cinfo);
  if (warnings > 0) {
    out.release();
    problem = fmt::format("damaged JPEG (libjpeg: {}{}); not used", error.warning,
                          warnings > 1 ? fmt::format(", and {} more warnings", warnings - 1) : std::string());
    return Direct::kFault;
  }
  return Direct::kDone;
}

// ---- PNG (libpng) ---------------------------------------------------------------------------------

struct PngInput {
  const std::uint8_t* data;
  std::size_t size;
  std::size_t pos;
  char message[256];
};

void pngRead(png_structp png, png_bytep dst, png_size_t size) {
  auto* in = static_cast<PngInput*>(png_get_io_ptr(png));
  if (in->pos + size > in->size) png_error(png, "PNG input buffer is incomplete");
  std::memcpy(dst, in->data + in->pos, size);
  in->pos += size;
}

void pngError(png_structp png, png_const_charp message) {
  auto* in = static_cast<PngInput*>(png_get_error_ptr(png));
  std::snprintf(in->message, sizeof in->message, "%s", message);
  png_longjmp(png, 1);
}

// An eXIf chunk anywhere: OpenCV applies its orientation, the direct path does not read it.
bool pngHasExif(const std::vector<std::uint8_t>& bytes) {
  std::size_t at = 8;
  while (at + 8 <= bytes.size()) {
    const std::uint32_t length = png_get_uint_32(bytes.data() + at);
    if (std::memcmp(bytes.data() + at + 4, "eXIf", 4) == 0) return true;
    if (std::memcmp(bytes.data() + at + 4, "IEND", 4) == 0) return false;
    at += 12 + static_cast<std::size_t>(length);
  }
  return false;
}

Direct decodePng(const std::vector<std::uint8_t>& bytes, ImageReadMode mode, double max_pixels, cv::Mat& out,
                 std::string& problem) {
  if (pngHasExif(bytes)) return Direct::kFallback;
  PngInput in{bytes.data(), bytes.size(), 0, ""};
  png_structp png = png_create_read_struct(PNG_LIBPNG_VER_STRING, &in, pngError, nullptr);
  if (!png) return Direct::kFallback;
  png_infop info = png_create_info_struct(png);
  png_infop end_info = png_create_info_struct(png);
  std::vector<png_bytep> rows;  // before setjmp: nothing with a destructor is made after it
  if (!info || !end_info || setjmp(png_jmpbuf(png))) {
    // OpenCV decodes with the same libpng and fails alike: no need to hand it over.
    png_destroy_read_struct(&png, &info, &end_info);
    out.release();
    problem = fmt::format("cannot decode (libpng: {})", in.message);
    return Direct::kFault;
  }
  png_set_read_fn(png, &in, pngRead);
  png_read_info(png, info);
  png_uint_32 width = 0, height = 0;
  int bit_depth = 0, color_type = 0;
  png_get_IHDR(png, info, &width, &height, &bit_depth, &color_type, nullptr, nullptr, nullptr);
  if (const std::string p = sizeProblem(width, height, max_pixels); !p.empty()) {
    png_destroy_read_struct(&png, &info, &end_info);
    problem = p;
    return Direct::kFault;
  }
  // The type cv::imread asks its PNG decoder for, and the transformations OpenCV 4.6's PngDecoder
  // sets for it, in its order.
  const bool color = mode == ImageReadMode::kColor;
  const int depth = mode == ImageReadMode::kAnyDepth && bit_depth == 16 ? CV_16U : CV_8U;
  if (depth == CV_8U && bit_depth == 16) png_set_strip_16(png);
  else png_set_swap(png);  // little-endian host: 16-bit samples to host order
  png_set_strip_alpha(png);  // fewer than four channels are asked for
  if (color_type == PNG_COLOR_TYPE_PALETTE) png_set_palette_to_rgb(png);
  if ((color_type & PNG_COLOR_MASK_COLOR) == 0 && bit_depth < 8) png_set_expand_gray_1_2_4_to_8(png);
  if ((color_type & PNG_COLOR_MASK_COLOR) && color) png_set_bgr(png);
  else if (color) png_set_gray_to_rgb(png);
  else png_set_rgb_to_gray(png, 1, 0.299, 0.587);
  png_set_interlace_handling(png);
  png_read_update_info(png, info);
  out.create(static_cast<int>(height), static_cast<int>(width), CV_MAKETYPE(depth, color ? 3 : 1));
  if (png_get_rowbytes(png, info) != out.cols * out.elemSize())
    png_error(png, "unexpected row size after the transformations");  // never with the calls above
  rows.resize(height);
  for (png_uint_32 y = 0; y < height; ++y) rows[y] = out.ptr<png_byte>(static_cast<int>(y));
  png_read_image(png, rows.data());
  png_read_end(png, end_info);
  png_destroy_read_struct(&png, &info, &end_info);
  return Direct::kDone;
}

// ---- OpenCV's codecs, opened on first use ----------------------------------------------------------

using DecodeFn = int (*)(const unsigned char*, std::size_t, int, cv::Mat*, char*, std::size_t);
using WriteFn = int (*)(const char*, const cv::Mat*, char*, std::size_t);

using VideoOpenFn = void* (*)(const char*, int, int, double, int, int, int, char*, std::size_t);
using VideoWriteFn = void (*)(void*, const cv::Mat*);
using VideoCloseFn = void (*)(void*);

struct Codecs {
  DecodeFn decode = nullptr;
  WriteFn write = nullptr;
  VideoOpenFn video_open = nullptr;
  VideoWriteFn video_write = nullptr;
  VideoCloseFn video_close = nullptr;
  std::string problem;
};

const Codecs& codecs() {
  static const Codecs loaded = [] {
    Codecs c;
    // Beside the library this function is in (build/lib, or the installation's lib folder).
    Dl_info self{};
    if (!dladdr(reinterpret_cast<void*>(&lastImageDecoder), &self) || !self.dli_fname) {
      c.problem = "cannot locate the framework library to find libsafeland_opencv_codecs.so";
      return c;
    }
    const std::string path = (std::filesystem::path(self.dli_fname).parent_path() / "libsafeland_opencv_codecs.so").string();
    void* handle = dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL | RTLD_NODELETE);
    if (!handle) {
      const char* e = dlerror();
      c.problem = fmt::format("cannot open OpenCV's codecs ({}): {}", path, e ? e : "unknown error");
      return c;
    }
    c.decode = reinterpret_cast<DecodeFn>(dlsym(handle, "safeland_opencv_decode"));
    c.write = reinterpret_cast<WriteFn>(dlsym(handle, "safeland_opencv_write"));
    c.video_open = reinterpret_cast<VideoOpenFn>(dlsym(handle, "safeland_opencv_video_open"));
    c.video_write = reinterpret_cast<VideoWriteFn>(dlsym(handle, "safeland_opencv_video_write"));
    c.video_close = reinterpret_cast<VideoCloseFn>(dlsym(handle, "safeland_opencv_video_close"));
    if (!c.decode || !c.write || !c.video_open || !c.video_write || !c.video_close) {
      c.problem = fmt::format("{} lacks one of the safeland_opencv_* functions (a library of another safeland build?)", path);
      c = Codecs{{}, {}, {}, {}, {}, c.problem};
    }
    return c;
  }();
  return loaded;
}

int cvFlags(ImageReadMode mode) {  // cv::IMREAD_COLOR, IMREAD_GRAYSCALE, IMREAD_ANYDEPTH
  switch (mode) {
    case ImageReadMode::kColor: return 1;
    case ImageReadMode::kGrayscale: return 0;
    case ImageReadMode::kAnyDepth: return 2;
  }
  return 1;
}

}  // namespace

const char* lastImageDecoder() { return last_decoder; }

Status decodeImage(const std::vector<std::uint8_t>& bytes, const std::string& name, ImageReadMode mode, double max_pixels,
                   cv::Mat& out) {
  out.release();
  last_decoder = "";
  std::string problem;
  Direct direct = Direct::kFallback;
  const char* decoder = "";
  if (bytes.size() >= 3 && bytes[0] == 0xFF && bytes[1] == 0xD8 && bytes[2] == 0xFF) {
    direct = decodeJpeg(bytes, mode, max_pixels, out, problem);
    decoder = "jpeg";
  } else if (bytes.size() >= 8 && png_sig_cmp(bytes.data(), 0, 8) == 0) {
    direct = decodePng(bytes, mode, max_pixels, out, problem);
    decoder = "png";
  } else {
    std::int64_t width = 0, height = 0;  // BMP's header; other formats are checked after decoding
    if (encodedImageSize(bytes, width, height))
      if (const std::string p = sizeProblem(width, height, max_pixels); !p.empty())
        return Status::invalidInput(fmt::format("{}: {}", name, p));
  }
  if (direct == Direct::kDone) {
    last_decoder = decoder;
    return Status::ok();
  }
  if (direct == Direct::kFault) return Status::invalidInput(fmt::format("{}: {}", name, problem));
  const Codecs& c = codecs();
  if (!c.decode) return Status::invalidInput(fmt::format("{}: {}", name, c.problem));
  char error[512] = "";
  if (!c.decode(bytes.data(), bytes.size(), cvFlags(mode), &out, error, sizeof error) || out.empty()) {
    out.release();
    return Status::invalidInput(fmt::format("{}: cannot decode{}", name, error[0] ? fmt::format(": {}", error) : std::string()));
  }
  if (const std::string p = sizeProblem(out.cols, out.rows, max_pixels); !p.empty()) {
    out.release();
    return Status::invalidInput(fmt::format("{}: {}", name, p));
  }
  last_decoder = "opencv";
  return Status::ok();
}

Status readImage(const std::string& path, ImageReadMode mode, cv::Mat& out, double max_pixels, std::uint64_t max_bytes) {
  std::vector<std::uint8_t> bytes;
  if (Status s = readRegularFile(path, max_bytes, "image", bytes); !s.isOk()) {
    out.release();
    return s;
  }
  return decodeImage(bytes, path, mode, max_pixels, out);
}

Status writeImage(const std::string& path, const cv::Mat& image) {
  const Codecs& c = codecs();
  if (!c.write) return Status::error(fmt::format("{}: cannot write: {}", path, c.problem));
  char error[512] = "";
  if (!c.write(path.c_str(), &image, error, sizeof error))
    return Status::error(fmt::format("{}: cannot write{}", path, error[0] ? fmt::format(": {}", error) : std::string()));
  return Status::ok();
}

bool VideoFileWriter::open(const std::string& path, int api_preference, int fourcc, double fps, cv::Size size, bool is_color) {
  release();
  problem_.clear();
  const Codecs& c = codecs();
  if (!c.video_open) {
    problem_ = c.problem;
    return false;
  }
  char error[512] = "";
  handle_ = c.video_open(path.c_str(), api_preference, fourcc, fps, size.width, size.height, is_color ? 1 : 0, error, sizeof error);
  if (!handle_) problem_ = error;
  return handle_ != nullptr;
}

void VideoFileWriter::write(const cv::Mat& image) {
  if (handle_) codecs().video_write(handle_, &image);
}

void VideoFileWriter::release() {
  if (handle_) codecs().video_close(handle_);
  handle_ = nullptr;
}

}  // namespace safeland
