#include "core/plot.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <map>

#include "core/error.h"

namespace vecset {
namespace {

// 3 x 5 glyphs, rows top to bottom, '1' = ink.
const std::map<char, const char*>& glyphs() {
  static const std::map<char, const char*> g{
      {'0', "111101101101111"}, {'1', "010110010010111"}, {'2', "111001111100111"},
      {'3', "111001111001111"}, {'4', "101101111001001"}, {'5', "111100111001111"},
      {'6', "111100111101111"}, {'7', "111001001001001"}, {'8', "111101111101111"},
      {'9', "111101111001111"}, {'.', "000000000000010"}, {'-', "000000111000000"},
      {'+', "000010111010000"}, {'_', "000000000000111"}, {':', "000010000010000"},
      {'/', "001001010100100"}, {'%', "101001010100101"}, {'=', "000111000111000"},
      {'(', "010100100100010"}, {')', "010001001001010"}, {' ', "000000000000000"},
      {'A', "010101111101101"}, {'B', "110101110101110"}, {'C', "011100100100011"},
      {'D', "110101101101110"}, {'E', "111100110100111"}, {'F', "111100110100100"},
      {'G', "011100101101011"}, {'H', "101101111101101"}, {'I', "111010010010111"},
      {'J', "001001001101010"}, {'K', "101101110101101"}, {'L', "100100100100111"},
      {'M', "101111111101101"}, {'N', "110101101101101"}, {'O', "010101101101010"},
      {'P', "110101110100100"}, {'Q', "010101101110011"}, {'R', "110101110101101"},
      {'S', "011100010001110"}, {'T', "111010010010010"}, {'U', "101101101101111"},
      {'V', "101101101101010"}, {'W', "101101111111101"}, {'X', "101101010101101"},
      {'Y', "101101010010010"}, {'Z', "111001010100111"},
  };
  return g;
}

void put(Image& im, int x, int y, const std::array<float, 3>& c) {
  if (x < 0 || y < 0 || x >= im.width || y >= im.height) return;
  for (int k = 0; k < 3; ++k) im.at(x, y, k) = c[k];
}

void line(Image& im, int x0, int y0, int x1, int y1, const std::array<float, 3>& c, int thick) {
  const int dx = std::abs(x1 - x0), dy = -std::abs(y1 - y0);
  const int sx = x0 < x1 ? 1 : -1, sy = y0 < y1 ? 1 : -1;
  int err = dx + dy;
  for (;;) {
    for (int a = 0; a < thick; ++a)
      for (int b = 0; b < thick; ++b) put(im, x0 + a, y0 + b, c);
    if (x0 == x1 && y0 == y1) break;
    const int e2 = 2 * err;
    if (e2 >= dy) {
      err += dy;
      x0 += sx;
    }
    if (e2 <= dx) {
      err += dx;
      y0 += sy;
    }
  }
}

std::string fmt_tick(double v) {
  char buf[32];
  const double a = std::abs(v);
  if (v == 0)
    return "0";
  else if (a >= 1e4 || a < 1e-2)
    std::snprintf(buf, sizeof(buf), "%.0e", v);
  else if (a >= 100)
    std::snprintf(buf, sizeof(buf), "%.0f", v);
  else
    std::snprintf(buf, sizeof(buf), "%.3g", v);
  return buf;
}

// "Nice" ticks covering [lo, hi].
std::vector<double> nice_ticks(double lo, double hi, int target) {
  std::vector<double> out;
  if (!(hi > lo)) return {lo};
  const double raw = (hi - lo) / std::max(1, target);
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  double step = mag;
  for (double m : {1.0, 2.0, 5.0, 10.0})
    if (m * mag >= raw) {
      step = m * mag;
      break;
    }
  for (double t = std::ceil(lo / step) * step; t <= hi + 1e-9 * step; t += step) out.push_back(t);
  return out;
}

}  // namespace

int draw_text(Image& image, int x, int y, const std::string& text, std::array<float, 3> color,
              int scale) {
  const auto& g = glyphs();
  int cx = x;
  for (char ch : text) {
    auto it = g.find(static_cast<char>(std::toupper(static_cast<unsigned char>(ch))));
    if (it != g.end()) {
      for (int r = 0; r < 5; ++r)
        for (int c = 0; c < 3; ++c)
          if (it->second[r * 3 + c] == '1')
            for (int a = 0; a < scale; ++a)
              for (int b = 0; b < scale; ++b)
                put(image, cx + c * scale + a, y + r * scale + b, color);
    }
    cx += 4 * scale;
  }
  return cx - x;
}

std::vector<double> ema(const std::vector<double>& y, double alpha) {
  std::vector<double> out;
  out.reserve(y.size());
  double acc = 0;
  bool started = false;
  for (double v : y) {
    if (!std::isfinite(v)) {
      out.push_back(started ? acc : v);
      continue;
    }
    acc = started ? (1 - alpha) * acc + alpha * v : v;
    started = true;
    out.push_back(acc);
  }
  return out;
}

Image line_plot(const std::vector<PlotSeries>& series, const PlotOptions& o) {
  VECSET_CHECK(o.width >= 64 && o.height >= 64, ErrorCode::kUsage, "line_plot: image too small");
  Image im(o.width, o.height, 3, 1.f);
  const int s = o.font_scale;
  const int left = 16 * s + 14, right = 10, top = 8 * s + 6, bottom = 7 * s + 10;
  const int pw = o.width - left - right, ph = o.height - top - bottom;
  auto ok = [&](double y) { return std::isfinite(y) && (!o.log_y || y > 0); };
  double xlo = INFINITY, xhi = -INFINITY, ylo = INFINITY, yhi = -INFINITY;
  for (const auto& se : series) {
    VECSET_CHECK(se.x.size() == se.y.size(), ErrorCode::kUsage, "line_plot: series ", se.name,
                 " has ", se.x.size(), " x values and ", se.y.size(), " y values");
    for (size_t i = 0; i < se.x.size(); ++i) {
      if (!ok(se.y[i]) || !std::isfinite(se.x[i])) continue;
      xlo = std::min(xlo, se.x[i]);
      xhi = std::max(xhi, se.x[i]);
      const double y = o.log_y ? std::log10(se.y[i]) : se.y[i];
      ylo = std::min(ylo, y);
      yhi = std::max(yhi, y);
    }
  }
  const std::array<float, 3> ink{0.f, 0.f, 0.f}, grid{0.88f, 0.88f, 0.88f};
  if (!o.title.empty()) draw_text(im, left, 3, o.title, ink, s);
  if (!(xhi >= xlo)) {  // nothing to draw
    draw_text(im, left + 10, top + ph / 2, "NO DATA", ink, s);
    return im;
  }
  if (xhi == xlo) xhi = xlo + 1;
  if (yhi == ylo) {
    ylo -= 0.5;
    yhi += 0.5;
  }
  const double ypad = 0.04 * (yhi - ylo);
  ylo -= ypad;
  yhi += ypad;
  auto px = [&](double x) { return left + int(std::lround((x - xlo) / (xhi - xlo) * (pw - 1))); };
  auto py = [&](double y) {
    return top + ph - 1 - int(std::lround((y - ylo) / (yhi - ylo) * (ph - 1)));
  };
  // Grid and tick labels.
  std::vector<double> yt;
  if (o.log_y) {
    for (double d = std::floor(ylo); d <= yhi; d += 1)
      if (d >= ylo) yt.push_back(d);
    if (yt.size() < 3) {  // about a decade or less: 1-2-3-5 steps
      yt.clear();
      for (double d = std::floor(ylo); d <= std::ceil(yhi); d += 1)
        for (double m : {1.0, 2.0, 3.0, 5.0}) {
          const double v = d + std::log10(m);
          if (v >= ylo && v <= yhi) yt.push_back(v);
        }
    }
  } else {
    yt = nice_ticks(ylo, yhi, 5);
  }
  for (double t : yt) {
    const int y = py(t);
    line(im, left, y, left + pw - 1, y, grid, 1);
    const std::string label = fmt_tick(o.log_y ? std::pow(10.0, t) : t);
    draw_text(im, left - 4 - int(label.size()) * 4 * s, y - 2 * s, label, ink, s);
  }
  for (double t : nice_ticks(xlo, xhi, 6)) {
    const int x = px(t);
    line(im, x, top, x, top + ph - 1, grid, 1);
    const std::string label = fmt_tick(t);
    draw_text(im, x - int(label.size()) * 2 * s, top + ph + 4, label, ink, s);
  }
  line(im, left, top, left, top + ph - 1, ink, 1);
  line(im, left, top + ph - 1, left + pw - 1, top + ph - 1, ink, 1);
  // Series.
  for (const auto& se : series) {
    int lx = 0, ly = 0;
    bool have = false;
    for (size_t i = 0; i < se.x.size(); ++i) {
      if (!ok(se.y[i]) || !std::isfinite(se.x[i])) {
        have = false;
        continue;
      }
      const int x = px(se.x[i]), y = py(o.log_y ? std::log10(se.y[i]) : se.y[i]);
      if (have)
        line(im, lx, ly, x, y, se.color, 2);
      else
        for (int a = -1; a <= 1; ++a)
          for (int b = -1; b <= 1; ++b) put(im, x + a, y + b, se.color);  // a marker
      lx = x;
      ly = y;
      have = true;
    }
  }
  // Legend, top right.
  int ly = top + 4;
  for (const auto& se : series) {
    if (se.name.empty()) continue;
    const int tw = int(se.name.size()) * 4 * s;
    const int x0 = left + pw - tw - 30;
    line(im, x0, ly + 2 * s, x0 + 18, ly + 2 * s, se.color, 2);
    draw_text(im, x0 + 24, ly, se.name, ink, s);
    ly += 7 * s;
  }
  return im;
}

Image bar_plot(const std::vector<std::string>& labels, const std::vector<double>& values,
               const BarOptions& o) {
  VECSET_CHECK(labels.size() == values.size(), ErrorCode::kUsage, "bar_plot: ", labels.size(),
               " labels for ", values.size(), " values");
  const int s = o.font_scale;
  size_t longest = 0;
  for (const auto& l : labels) longest = std::max(longest, l.size());
  const int left = static_cast<int>(longest) * 4 * s + 12, right = 9 * 4 * s + 8;
  const int top = o.title.empty() ? 6 : 8 * s + 8;
  const int h = top + static_cast<int>(labels.size()) * o.bar_height + 8;
  VECSET_CHECK(o.width > left + right + 32, ErrorCode::kUsage, "bar_plot: image too narrow");
  Image im(o.width, h, 3, 1.f);
  const std::array<float, 3> ink{0.f, 0.f, 0.f};
  if (!o.title.empty()) draw_text(im, 6, 4, o.title, ink, s);
  double hi = 0;
  for (double v : values)
    if (std::isfinite(v)) hi = std::max(hi, v);
  if (hi <= 0) hi = 1;
  const int pw = o.width - left - right;
  for (size_t i = 0; i < labels.size(); ++i) {
    const int y0 = top + static_cast<int>(i) * o.bar_height;
    const int ty = y0 + (o.bar_height - 5 * s) / 2;
    draw_text(im, 6, ty, labels[i], ink, s);
    const double v = values[i];
    if (!std::isfinite(v)) {
      draw_text(im, left + 4, ty, "N/A", ink, s);
      continue;
    }
    const int len = static_cast<int>(std::lround(std::max(0.0, v) / hi * pw));
    for (int y = y0 + 3; y < y0 + o.bar_height - 3; ++y)
      for (int x = left; x < left + len; ++x) put(im, x, y, o.color);
    draw_text(im, left + len + 6, ty, fmt_tick(v), ink, s);
  }
  for (int y = top; y < h - 8; ++y) put(im, left - 1, y, ink);  // the zero axis
  return im;
}

}  // namespace vecset
