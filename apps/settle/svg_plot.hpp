#pragma once
// Small self-contained SVG plots for the HTML report: line and scatter series on linear or
// logarithmic axes with ticks, labels and a legend. No dependencies, so the report opens
// anywhere offline.

#include <limits>
#include <string>
#include <vector>

namespace settle::cli {

/// One series of a plot: x/y of equal length, drawn as a polyline or as dots.
struct PlotSeries {
  std::string label;
  std::vector<double> x, y;
  std::string color;   // CSS colour; empty picks from the palette
  bool dots = false;   // scatter instead of a line
  double width = 1.5;  // line width; a dot's radius is 1.5 times it
};

/// A plot: title, axis labels, series, optional fixed ranges (NaN = automatic).
struct Plot {
  std::string title, x_label, y_label;
  std::vector<PlotSeries> series;
  static constexpr double kAuto = std::numeric_limits<double>::quiet_NaN();
  double x_min = kAuto, x_max = kAuto, y_min = kAuto, y_max = kAuto;
  int width_px = 640, height_px = 320;
  /// Draw the y = x diagonal (for predicted-vs-measured plots).
  bool diagonal = false;
  /// Logarithmic y axis (decade ticks), for values that span decades such as a residual
  /// decaying to the noise; values at or below y_min (or, when automatic, a thousandth of the
  /// largest value) are drawn at the bottom.
  bool y_log = false;
};

/// Renders the plot as an inline <svg> element.
std::string render_svg(const Plot& plot);

/// One colour per method (a shaper design, "none", a model command) across every figure of
/// every report (demo, tune), so a shaper keeps its colour; "" for a name it does not know
/// (the plot's palette then picks one).
std::string method_colour(const std::string& method);

/// Escapes text for HTML/SVG content.
std::string html_escape(const std::string& text);

}  // namespace settle::cli
