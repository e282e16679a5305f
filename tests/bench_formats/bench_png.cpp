// Our PNG writer (io/png.h) against libpng on the pictures `sparseworld visualize` writes (docs/architecture.md,
// "File formats"): each PNG of a folder is decoded with ours, then encoded by both at zlib level 6 with adaptive
// row filters (libpng: PNG_ALL_FILTERS, its default heuristic), `--repeats` times (best time); both outputs are
// decoded again and must give the same pixels.
// Usage: bench_png DIR [--repeats N] [--max-files N]
#include <png.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include "io/files.h"
#include "io/png.h"

namespace {

double now() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }

void append(png_structp p, png_bytep data, png_size_t n) {
  static_cast<std::string*>(png_get_io_ptr(p))->append(reinterpret_cast<const char*>(data), n);
}
void no_flush(png_structp) {}

std::string libpng_encode(const sw::PngImage& img) {
  std::string out;
  png_structp p = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
  png_infop info = png_create_info_struct(p);
  if (setjmp(png_jmpbuf(p))) {
    png_destroy_write_struct(&p, &info);
    return {};
  }
  png_set_write_fn(p, &out, append, no_flush);
  png_set_IHDR(p, info, img.width, img.height, 8, PNG_COLOR_TYPE_RGB, PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT,
               PNG_FILTER_TYPE_DEFAULT);
  png_set_compression_level(p, 6);
  png_set_filter(p, 0, PNG_ALL_FILTERS);
  png_write_info(p, info);
  for (int y = 0; y < img.height; ++y)
    png_write_row(p, const_cast<png_bytep>(img.rgb.data() + static_cast<size_t>(y) * img.width * 3));
  png_write_end(p, nullptr);
  png_destroy_write_struct(&p, &info);
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: bench_png DIR [--repeats N] [--max-files N]\n");
    return 2;
  }
  int repeats = 3, max_files = 20;
  for (int i = 2; i + 1 < argc; ++i) {
    if (std::string(argv[i]) == "--repeats") repeats = std::stoi(argv[i + 1]);
    if (std::string(argv[i]) == "--max-files") max_files = std::stoi(argv[i + 1]);
  }
  std::vector<std::filesystem::path> files;
  for (const auto& e : std::filesystem::recursive_directory_iterator(argv[1]))
    if (e.path().extension() == ".png") files.push_back(e.path());
  std::sort(files.begin(), files.end());
  if (static_cast<int>(files.size()) > max_files) files.resize(static_cast<size_t>(max_files));
  std::printf("readers: ours (io/png.h), libpng %s; %zu files, zlib level 6, adaptive filters\n", PNG_LIBPNG_VER_STRING,
              files.size());
  double mpix = 0, t_ours = 0, t_lib = 0, b_ours = 0, b_lib = 0;
  for (const auto& f : files) {
    const sw::PngImage img = sw::decode_png(sw::read_file_bytes(f.string()), f.string());
    double best_o = 1e30, best_l = 1e30;
    std::string o, l;
    for (int k = 0; k < repeats; ++k) {
      double t0 = now();
      o = sw::encode_png(img.rgb.data(), img.width, img.height, 6);
      best_o = std::min(best_o, now() - t0);
      t0 = now();
      l = libpng_encode(img);
      best_l = std::min(best_l, now() - t0);
    }
    if (sw::decode_png(o, "ours").rgb != img.rgb || sw::decode_png(l, "libpng").rgb != img.rgb) {
      std::fprintf(stderr, "%s: a re-encoded image decodes to other pixels\n", f.c_str());
      return 1;
    }
    mpix += img.width * double(img.height) / 1e6;
    t_ours += best_o;
    t_lib += best_l;
    b_ours += o.size();
    b_lib += l.size();
  }
  std::printf("| writer | s for %.1f Mpixel (best of %d) | Mpixel/s | MB written |\n|---|---:|---:|---:|\n", mpix, repeats);
  std::printf("| ours | %.3f | %.1f | %.2f |\n| libpng | %.3f | %.1f | %.2f |\n", t_ours, mpix / t_ours, b_ours / 1e6, t_lib,
              mpix / t_lib, b_lib / 1e6);
  return 0;
}
