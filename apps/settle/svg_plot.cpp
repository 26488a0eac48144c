#include "svg_plot.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <utility>

namespace settle::cli {
namespace {

const char* const kPalette[] = {"#444444", "#1f77b4", "#d62728", "#2ca02c",
                                "#9467bd", "#ff7f0e", "#17becf", "#8c564b"};

std::string num(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.2f", v);
  return b;
}

// "Nice" tick step (1, 2 or 5 × 10^k) giving about `target` ticks over the span.
double tick_step(double span, int target) {
  const double raw = span / std::max(1, target);
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 5.0, 10.0}) {
    if (raw <= m * mag) return m * mag;
  }
  return 10.0 * mag;
}

std::string tick_label(double v, double step) {
  char b[32];
  const int digits = std::max(0, static_cast<int>(-std::floor(std::log10(step) + 1e-9)));
  std::snprintf(b, sizeof b, "%.*f", digits, std::abs(v) < step * 1e-6 ? 0.0 : v);
  return b;
}

}  // namespace

std::string html_escape(const std::string& text) {
  std::string out;
  for (char c : text) {
    switch (c) {
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '&':
        out += "&amp;";
        break;
      case '"':
        out += "&quot;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

std::string method_colour(const std::string& method) {
  static const std::pair<const char*, const char*> kColours[] = {
      {"none", "#444444"},    {"zv", "#1f77b4"},    {"zvd", "#d62728"},    {"zvdd", "#e7ba52"},
      {"zvddd", "#393b79"},   {"mzv", "#637939"},   {"ei", "#2ca02c"},     {"ei2", "#9467bd"},
      {"ei3", "#ff7f0e"},     {"si", "#17becf"},    {"model", "#000000"},  {"model+zv", "#e377c2"},
      {"zvd*zvd", "#8c564b"}, {"ei*ei", "#bcbd22"}, {"ei2*ei2", "#7f7f7f"}};
  for (const auto& [name, colour] : kColours)
    if (method == name) return colour;
  return "";
}

std::string render_svg(const Plot& plot) {
  double x0 = std::numeric_limits<double>::infinity(), x1 = -x0, y0 = x0, y1 = -x0;
  for (const auto& s : plot.series) {
    for (std::size_t i = 0; i < std::min(s.x.size(), s.y.size()); ++i) {
      if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) continue;
      x0 = std::min(x0, s.x[i]);
      x1 = std::max(x1, s.x[i]);
      y0 = std::min(y0, s.y[i]);
      y1 = std::max(y1, s.y[i]);
    }
  }
  if (!std::isfinite(x0)) x0 = 0, x1 = 1, y0 = 0, y1 = 1;
  if (plot.y_log) {
    // Whole decades from the floor (y_min, else a thousandth of the largest value) up.
    y1 = std::isfinite(plot.y_max) ? plot.y_max : std::max(y1, 1e-300);
    const double floor = std::isfinite(plot.y_min) && plot.y_min > 0 ? plot.y_min : y1 * 1e-3;
    y0 = std::pow(10.0, std::floor(std::log10(floor) + 1e-9));
    y1 = std::pow(10.0, std::ceil(std::log10(y1) - 1e-9));
    if (y1 <= y0) y1 = 10 * y0;
  }
  if (std::isfinite(plot.x_min)) x0 = plot.x_min;
  if (std::isfinite(plot.x_max)) x1 = plot.x_max;
  if (std::isfinite(plot.y_min) && !plot.y_log) y0 = plot.y_min;
  if (std::isfinite(plot.y_max) && !plot.y_log) y1 = plot.y_max;
  if (plot.diagonal) x0 = y0 = std::min(x0, y0), x1 = y1 = std::max(x1, y1);
  if (x1 <= x0) x1 = x0 + 1;
  if (y1 <= y0) y1 = y0 + 1;
  if (!plot.y_log && (!std::isfinite(plot.y_min) || !std::isfinite(plot.y_max))) {
    const double pad = 0.05 * (y1 - y0);
    if (!std::isfinite(plot.y_min)) y0 -= pad;
    if (!std::isfinite(plot.y_max)) y1 += pad;
  }
  // The legend's column is as wide as its longest label (about 6.5 px per character at 11 px),
  // and the plot as tall as the legend needs, so that neither is ever cut.
  std::size_t longest = 0;
  for (const auto& s : plot.series) longest = std::max(longest, s.label.size());
  const double left = 64, top = 28, bottom = 44;
  const double right = std::max(150.0, 40.0 + 6.5 * static_cast<double>(longest));
  const double w = plot.width_px + std::max(0.0, right - 150.0);
  const double h =
      std::max<double>(plot.height_px, top + 24 + 16.0 * static_cast<double>(plot.series.size()));
  const double pw = w - left - right, ph = h - top - bottom;
  // The y axis as drawn: log10 of the value on a logarithmic axis (values at or below the
  // floor are drawn on it).
  auto ty = [&](double y) { return plot.y_log ? std::log10(std::max(y, y0)) : y; };
  const double ty0 = ty(y0), ty1 = ty(y1);
  auto px = [&](double x) { return left + (x - x0) / (x1 - x0) * pw; };
  auto py = [&](double y) { return top + (1.0 - (ty(y) - ty0) / (ty1 - ty0)) * ph; };

  std::string svg = "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" + num(w) + "\" height=\"" +
                    num(h) + "\" viewBox=\"0 0 " + num(w) + " " + num(h) +
                    "\" font-family=\"sans-serif\" font-size=\"11\">\n";
  svg += "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
  svg += "<text x=\"" + num(left) + "\" y=\"16\" font-size=\"13\" font-weight=\"bold\">" +
         html_escape(plot.title) + "</text>\n";
  // Grid and ticks.
  const double xs = tick_step(x1 - x0, 6), ys = tick_step(y1 - y0, 5);
  for (double t = std::ceil(x0 / xs) * xs; t <= x1 + 1e-9 * xs; t += xs) {
    svg += "<line x1=\"" + num(px(t)) + "\" y1=\"" + num(top) + "\" x2=\"" + num(px(t)) +
           "\" y2=\"" + num(top + ph) + "\" stroke=\"#e5e5e5\"/>\n";
    svg += "<text x=\"" + num(px(t)) + "\" y=\"" + num(top + ph + 14) +
           "\" text-anchor=\"middle\">" + tick_label(t, xs) + "</text>\n";
  }
  auto y_tick = [&](double t, const std::string& label) {
    svg += "<line x1=\"" + num(left) + "\" y1=\"" + num(py(t)) + "\" x2=\"" + num(left + pw) +
           "\" y2=\"" + num(py(t)) + "\" stroke=\"#e5e5e5\"/>\n";
    svg += "<text x=\"" + num(left - 6) + "\" y=\"" + num(py(t) + 4) + "\" text-anchor=\"end\">" +
           label + "</text>\n";
  };
  if (plot.y_log) {
    for (double e = std::round(ty0); e <= std::round(ty1); e += 1) {
      char b[32];
      std::snprintf(b, sizeof b, "%g", std::pow(10.0, e));
      y_tick(std::pow(10.0, e), b);
    }
  } else {
    for (double t = std::ceil(y0 / ys) * ys; t <= y1 + 1e-9 * ys; t += ys)
      y_tick(t, tick_label(t, ys));
  }
  svg += "<rect x=\"" + num(left) + "\" y=\"" + num(top) + "\" width=\"" + num(pw) +
         "\" height=\"" + num(ph) + "\" fill=\"none\" stroke=\"#888\"/>\n";
  svg += "<text x=\"" + num(left + pw / 2) + "\" y=\"" + num(h - 8) + "\" text-anchor=\"middle\">" +
         html_escape(plot.x_label) + "</text>\n";
  svg += "<text transform=\"translate(14," + num(top + ph / 2) +
         ") rotate(-90)\" text-anchor=\"middle\">" + html_escape(plot.y_label) + "</text>\n";
  // Clip ids must be unique within the HTML page holding several plots.
  static int plot_counter = 0;
  const std::string clip = "clip" + std::to_string(++plot_counter);
  svg += "<clipPath id=\"" + clip + "\"><rect x=\"" + num(left) + "\" y=\"" + num(top) +
         "\" width=\"" + num(pw) + "\" height=\"" + num(ph) + "\"/></clipPath>\n";
  if (plot.diagonal) {
    svg += "<line x1=\"" + num(px(x0)) + "\" y1=\"" + num(py(y0)) + "\" x2=\"" + num(px(x1)) +
           "\" y2=\"" + num(py(y1)) + "\" stroke=\"#999\" stroke-dasharray=\"4 3\"/>\n";
  }
  for (std::size_t k = 0; k < plot.series.size(); ++k) {
    const auto& s = plot.series[k];
    const std::string color = s.color.empty() ? kPalette[k % 8] : s.color;
    const std::size_t n = std::min(s.x.size(), s.y.size());
    if (s.dots) {
      svg += "<g fill=\"" + color + "\" fill-opacity=\"0.6\" clip-path=\"url(#" + clip + ")\">";
      for (std::size_t i = 0; i < n; ++i) {
        svg += "<circle cx=\"" + num(px(s.x[i])) + "\" cy=\"" + num(py(s.y[i])) + "\" r=\"" +
               num(1.5 * s.width) + "\"/>";
      }
      svg += "</g>\n";
    } else {
      // Thin the polyline to about 2 points per pixel: a 26.667 kHz trace has far more.
      const std::size_t stride = std::max<std::size_t>(1, n / static_cast<std::size_t>(2 * pw));
      svg += "<polyline fill=\"none\" stroke=\"" + color + "\" stroke-width=\"" + num(s.width) +
             "\" clip-path=\"url(#" + clip + ")\" points=\"";
      for (std::size_t i = 0; i < n; i += stride) {
        if (i + stride < n && stride > 1) {
          // Keep the extremes of each bucket so peaks are not lost by thinning.
          std::size_t lo = i, hi = i;
          for (std::size_t j = i; j < std::min(n, i + stride); ++j) {
            if (s.y[j] < s.y[lo]) lo = j;
            if (s.y[j] > s.y[hi]) hi = j;
          }
          const std::size_t a = std::min(lo, hi), b = std::max(lo, hi);
          svg += num(px(s.x[a])) + "," + num(py(s.y[a])) + " " + num(px(s.x[b])) + "," +
                 num(py(s.y[b])) + " ";
        } else {
          svg += num(px(s.x[i])) + "," + num(py(s.y[i])) + " ";
        }
      }
      svg += "\"/>\n";
    }
    const double ly = top + 12 + 16.0 * static_cast<double>(k);
    svg += "<rect x=\"" + num(left + pw + 10) + "\" y=\"" + num(ly - 8) +
           "\" width=\"14\" height=\"4\" fill=\"" + color + "\"/>";
    svg += "<text x=\"" + num(left + pw + 28) + "\" y=\"" + num(ly - 2) + "\">" +
           html_escape(s.label) + "</text>\n";
  }
  svg += "</svg>\n";
  return svg;
}

}  // namespace settle::cli
