// settle tune: a user's recording to a recommended shaper, with the evidence. Identifies the
// dominant mode of the free decay, scores every shaper design by its delay and its worst-case
// residual over the mode's uncertainty band widened to --margin (tune.hpp), recommends one
// with the reason, and writes --report FILE.html: the record's spectrum with the identified
// model's, the decay with its fit, and every shaper's residual curve.

#include <algorithm>
#include <cmath>
#include <complex>
#include <cstdio>
#include <memory>
#include <nlohmann/json.hpp>
#include <numbers>
#include <sstream>
#include <utility>

#include "cli.hpp"
#include "identify_options.hpp"
#include "settle/error.hpp"
#include "settle/identify.hpp"
#include "settle/io.hpp"
#include "settle/model_io.hpp"
#include "settle/tune.hpp"
#include "svg_plot.hpp"

namespace settle::cli {
namespace {

struct TuneArgs {
  std::string file;
  std::string signal;
  std::string time;
  std::optional<double> record_rate_hz;
  IdentifyCliOptions identify;
  double sample_rate_hz = 0.0;
  double margin_percent = 10.0;
  double vtol = 0.05;
  double sigma = 2.0;
  std::string shapers;
  std::string report;
  Format format = Format::text;
  // From a pose model instead of a record.
  std::string model;
  std::string pose_deg;
  std::optional<double> payload_kg;
  bool allow_extrapolation = false;
};

std::string fmt(const char* f, double v) {
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

std::string pct(double v) {
  return fmt(v < 0.001 ? "%.2g %%" : "%.1f %%", 100.0 * v);
}

// The fitted model of the decay window at time t: offset + Σ A e^{−ζωτ} cos(ω_d τ + φ) over the
// modes and the persistent oscillations, τ = t − the window's start.
double model_at(const IdentifyResult& r, double t) {
  double s = r.offset;
  const double tau = t - r.segment.start_s;
  for (const auto* list : {&r.modes, &r.persistent}) {
    for (const IdentifiedMode& m : *list) {
      const double w = 2.0 * std::numbers::pi * m.frequency_hz;
      const double wd = w * std::sqrt(std::max(0.0, 1.0 - m.damping_ratio * m.damping_ratio));
      s += m.amplitude * std::exp(-m.damping_ratio * w * tau) * std::cos(wd * tau + m.phase_rad);
    }
  }
  return s;
}

// |Σ x_n w_n e^{−i2πf t_n}| at each frequency (Hann window over the samples; the time stamps as
// recorded, so a non-uniform record is transformed as it is).
std::vector<double> spectrum(const std::vector<double>& t, const std::vector<double>& x,
                             const std::vector<double>& f) {
  const std::size_t n = x.size();
  std::vector<double> windowed(n);
  for (std::size_t i = 0; i < n; ++i) {
    windowed[i] =
        x[i] * (0.5 - 0.5 * std::cos(2.0 * std::numbers::pi * static_cast<double>(i) /
                                     static_cast<double>(std::max<std::size_t>(1, n - 1))));
  }
  std::vector<double> out;
  for (double fk : f) {
    std::complex<double> acc = 0.0;
    const double w = -2.0 * std::numbers::pi * fk;
    for (std::size_t i = 0; i < n; ++i) acc += windowed[i] * std::polar(1.0, w * t[i]);
    out.push_back(std::abs(acc));
  }
  return out;
}

// A report figure: 900 px wide, with its title, axis labels and (NaN: automatic) y range.
Plot figure(std::string title, std::string x_label, std::string y_label, int height_px,
            double y_min = Plot::kAuto, double y_max = Plot::kAuto) {
  Plot p;
  p.title = std::move(title);
  p.x_label = std::move(x_label);
  p.y_label = std::move(y_label);
  p.width_px = 900;
  p.height_px = height_px;
  p.y_min = y_min;
  p.y_max = y_max;
  return p;
}

double db(double v, double reference) {
  return 20.0 * std::log10(std::max(v / reference, 1e-6));  // floored at −120 dB
}

// The text table; `head` names where the mode came from (its first lines) and `whose` says
// whose mode it is ("dominant of 3", "predicted by the physics model").
std::string tune_text(const std::string& head, const std::string& whose, const TuneResult& t) {
  std::string out = head;
  out += "mode      " + fmt("%.5f", t.mode.frequency_hz) + " ± " + fmt("%.3g", t.frequency_std_hz) +
         " Hz, damping " + fmt("%.5f", t.mode.damping_ratio) + " ± " + fmt("%.3g", t.damping_std) +
         " (" + whose + ")\n";
  out += "band      " + fmt("%.4f", t.band_hz.low) + " - " + fmt("%.4f", t.band_hz.high) +
         " Hz (±" + fmt("%g", 100 * t.options.margin) + " % margin, ±" +
         fmt("%g", t.options.sigma_factor) + " sigma = ±" +
         fmt("%.3g", t.options.sigma_factor * t.frequency_std_hz) + " Hz), damping " +
         fmt("%.4f", t.damping.low) + " - " + fmt("%.4f", t.damping.high) + "\n";
  out += "grid      " +
         (t.options.sample_rate_hz > 0 ? fmt("%g Hz command rate", t.options.sample_rate_hz)
                                       : std::string("continuous time")) +
         ", tolerance " + pct(t.options.vtol) + "\n\n";
  out += "   shaper  impulses  delay [s]  worst V  at [Hz]   V at mode\n";
  for (std::size_t i = 0; i < t.candidates.size(); ++i) {
    const TuneCandidate& c = t.candidates[i];
    char line[160];
    std::snprintf(line, sizeof line, "%s %-7s %9zu %10.4f %8s %8.3f %10s%s\n",
                  i == t.recommended ? "*" : " ", c.shaper.name.c_str(), c.shaper.impulses.size(),
                  c.delay_s, pct(c.worst.residual).c_str(), c.worst.frequency_hz,
                  pct(c.residual_at_mode).c_str(), c.pareto ? "  (pareto)" : "");
    out += line;
  }
  for (const std::string& s : t.skipped) out += "  not designed: " + s + "\n";
  out += "\nrecommendation: " + t.reason + "\n";
  return out;
}

// The JSON result; `j` holds where the mode came from already.
nlohmann::ordered_json tune_json(nlohmann::ordered_json j, const TuneResult& t) {
  j["mode"] = {{"frequency_hz", t.mode.frequency_hz},
               {"damping_ratio", t.mode.damping_ratio},
               {"frequency_std_hz", t.frequency_std_hz},
               {"damping_std", t.damping_std}};
  j["band_hz"] = {{"low", t.band_hz.low}, {"high", t.band_hz.high}};
  j["damping_range"] = {{"low", t.damping.low}, {"high", t.damping.high}};
  j["dampings"] = t.options.dampings;
  j["margin"] = t.options.margin;
  j["sigma_factor"] = t.options.sigma_factor;
  j["vtol"] = t.options.vtol;
  j["sample_rate_hz"] = t.options.sample_rate_hz;
  j["shapers"] = nlohmann::ordered_json::array();
  for (const TuneCandidate& c : t.candidates) {
    nlohmann::ordered_json s = nlohmann::ordered_json::parse(shaper_to_json(c.shaper, -1));
    s["delay_s"] = c.delay_s;
    s["worst_residual"] = c.worst.residual;
    s["worst_at_hz"] = c.worst.frequency_hz;
    s["worst_at_damping"] = c.worst.damping_ratio;
    s["residual_at_mode"] = c.residual_at_mode;
    s["meets_vtol"] = c.meets_vtol;
    s["pareto"] = c.pareto;
    j["shapers"].push_back(s);
  }
  j["skipped"] = t.skipped;
  j["recommendation"] = {{"shaper", t.candidates[t.recommended].shaper.name}, {"reason", t.reason}};
  return j;
}

// The record's two figures (its spectrum with the model's, the decay with its fit) as HTML.
std::string record_figures(const std::string& signal, const std::vector<double>& time,
                           const std::vector<double>& x, const IdentifyResult& id,
                           const TuneResult& t) {
  const std::size_t b = id.segment.begin, e = std::min(id.segment.end, x.size());
  std::vector<double> ts(time.begin() + static_cast<std::ptrdiff_t>(b),
                         time.begin() + static_cast<std::ptrdiff_t>(e));
  std::vector<double> xs, fit;
  for (std::size_t i = b; i < e; ++i) {
    xs.push_back(x[i] - id.offset);
    fit.push_back(model_at(id, time[i]) - id.offset);
  }
  // Figure 1: spectra, up to 1.25× the highest fitted oscillation (≥ 3× the mode), ≤ Nyquist.
  double top_hz = 3.0 * t.mode.frequency_hz;
  for (const auto* list : {&id.modes, &id.persistent})
    for (const IdentifiedMode& m : *list) top_hz = std::max(top_hz, 1.25 * m.frequency_hz);
  top_hz = std::min(top_hz, 0.5 * id.sample_rate_hz);
  // The DFT costs samples × frequencies: thin a long window to ≤ 20000 samples (keeping every
  // k-th, whose Nyquist frequency stays above top_hz) and use ≤ 800 frequencies.
  const std::size_t k = std::max<std::size_t>(
      1, std::min(xs.size() / 20000 + 1,
                  static_cast<std::size_t>(std::max(1.0, 0.5 * id.sample_rate_hz / top_hz / 1.2))));
  std::vector<double> tk, xk, mk;
  for (std::size_t i = 0; i < xs.size(); i += k) {
    tk.push_back(ts[i]);
    xk.push_back(xs[i]);
    mk.push_back(fit[i]);
  }
  std::vector<double> f;
  for (int i = 0; i <= 800; ++i) f.push_back(top_hz * i / 800.0);
  const auto sx = spectrum(tk, xk, f), sm = spectrum(tk, mk, f);
  const double ref = std::max(*std::max_element(sx.begin(), sx.end()), 1e-300);
  Plot spec = figure("Spectrum of the decay window", "frequency [Hz]", "magnitude [dB re peak]",
                     340, -80, 5);
  PlotSeries rec{"record", f, {}, "#444444"}, mod{"fitted model", f, {}, "#d62728"};
  for (std::size_t i = 0; i < f.size(); ++i) {
    rec.y.push_back(db(sx[i], ref));
    mod.y.push_back(db(sm[i], ref));
  }
  mod.width = 1.2;
  spec.series = {rec, mod};
  PlotSeries mark{"identified f", {t.mode.frequency_hz, t.mode.frequency_hz}, {-80, 5}, "#2ca02c"};
  mark.width = 1.0;
  spec.series.push_back(mark);

  // Figure 2: the decay and its fit over the first 30 periods of the mode (a long window's
  // cycles would merge), the fit drawn under the record.
  const double shown_s = std::min(ts.back() - ts.front(), 30.0 / t.mode.frequency_hz);
  std::size_t shown = 0;
  while (shown < ts.size() && ts[shown] <= ts.front() + shown_s) ++shown;
  const auto first = [shown](const std::vector<double>& v) {
    return std::vector<double>(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(shown));
  };
  Plot decay = figure("Free decay and the identified model", "time [s]",
                      signal + " minus offset [signal units]", 320);
  decay.series = {{"fitted model", first(ts), first(fit), "#d62728", false, 2.4},
                  {"record", first(ts), first(xs), "#444444", false, 0.9}};

  return "<figure>" + render_svg(spec) +
         "<figcaption>The record's spectrum over the decay window (Hann window) and the "
         "identified model's: the model's peaks should sit on the record's.</figcaption>"
         "</figure>\n<figure>" +
         render_svg(decay) + "<figcaption>The first " + fmt("%.2f", shown_s) +
         " s of the decay window as recorded (grey) and the fitted sum of damped oscillations "
         "(red) under it.</figcaption></figure>\n";
}

// The report page: the recommendation, `about` (where the mode came from, HTML), the table,
// `figures` (HTML, may be empty) and every shaper's residual curve.
std::string tune_page(const std::string& title, const std::string& about,
                      const std::string& figures, const TuneResult& t) {
  // Every shaper's residual over 0.5–1.5× the mode, in dB, with the band.
  Plot curves = figure("Residual vibration of each shaper", "mode frequency [Hz]",
                       "residual V [dB] (0 dB = unshaped)", 440, -60, 5);
  const double lo = std::min(0.5 * t.mode.frequency_hz, 0.9 * t.band_hz.low);
  const double hi = std::max(1.5 * t.mode.frequency_hz, 1.1 * t.band_hz.high);
  for (const TuneCandidate& c : t.candidates) {
    PlotSeries s;
    s.label = c.shaper.name + fmt(" %.3f s", c.delay_s);
    s.color = method_colour(c.shaper.name);
    s.width = &c == &t.candidates[t.recommended] ? 2.6 : 1.3;
    for (int i = 0; i <= 600; ++i) {
      const double fi = lo + (hi - lo) * i / 600.0;
      s.x.push_back(fi);
      s.y.push_back(db(residual_vibration(c.shaper, Mode{fi, t.mode.damping_ratio}), 1.0));
    }
    curves.series.push_back(std::move(s));
  }
  const double vdb = db(t.options.vtol, 1.0);
  curves.series.push_back({"tolerance", {lo, hi}, {vdb, vdb}, "#999999", false, 1.0});
  curves.series.push_back({"band edges",
                           {t.band_hz.low, t.band_hz.low, t.band_hz.high, t.band_hz.high},
                           {-60, 5, 5, -60},
                           "#000000",
                           false,
                           1.0});

  std::string rows;
  for (std::size_t i = 0; i < t.candidates.size(); ++i) {
    const TuneCandidate& c = t.candidates[i];
    rows += "<tr" + std::string(i == t.recommended ? " style=\"font-weight:bold\"" : "") +
            "><td style=\"text-align:left;color:" + method_colour(c.shaper.name) + "\">" +
            html_escape(c.shaper.name) + "</td><td>" + std::to_string(c.shaper.impulses.size()) +
            "</td><td>" + fmt("%.4f", c.delay_s) + "</td><td>" + pct(c.worst.residual) +
            "</td><td>" + fmt("%.3f", c.worst.frequency_hz) + "</td><td>" +
            pct(c.residual_at_mode) + "</td><td>" + (c.pareto ? "yes" : "") + "</td></tr>\n";
  }
  const std::string band = fmt("%.3f", t.band_hz.low) + "–" + fmt("%.3f", t.band_hz.high) + " Hz";
  return "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>settle tune</title>\n"
         "<style>body{font-family:sans-serif;max-width:940px;margin:1em auto;color:#222}"
         "table{border-collapse:collapse;margin:.5em 0}td,th{border:1px solid #bbb;padding:2px "
         "8px;text-align:right}th{background:#eee}svg{display:block;margin:.5em 0}"
         "figcaption{font-size:90%;color:#444;margin-bottom:1.2em}</style></head><body>\n"
         "<h1>settle tune: " +
         html_escape(title) + "</h1>\n<p><b>Recommendation:</b> " + html_escape(t.reason) +
         "</p>\n<p>" + about + ". Band " + band + ", damping " + fmt("%.4f", t.damping.low) + "–" +
         fmt("%.4f", t.damping.high) + "; " +
         (t.options.sample_rate_hz > 0 ? fmt("%g Hz command grid", t.options.sample_rate_hz)
                                       : std::string("continuous time")) +
         ".</p>\n<table><tr><th>shaper</th><th>impulses</th><th>delay [s]</th><th>worst V over "
         "the band</th><th>at [Hz]</th><th>V at the mode</th><th>Pareto</th></tr>\n" +
         rows + "</table>\n" + figures + "<figure>" + render_svg(curves) +
         "<figcaption>Each shaper's residual vibration against the mode's true frequency, at "
         "the identified damping, in dB (−26 dB = 5 %); the vertical lines bound the band the "
         "worst case is taken over, the grey line is the tolerance, the thick curve is the "
         "recommendation.</figcaption></figure>\n</body></html>\n";
}

std::vector<ShaperKind> parse_kinds(const std::string& list) {
  std::vector<ShaperKind> out;
  std::stringstream in(list);
  for (std::string name; std::getline(in, name, ',');) out.push_back(parse_shaper_kind(name));
  return out;
}

// settle tune --model: the mode a pose model predicts at --pose-deg and --payload-kg, with
// its std, instead of an identified one. A prediction far outside the calibration is refused
// as `settle shape --model` refuses it, unless --allow-extrapolation.
void tune_from_model(const TuneArgs& a, const CLI::App& cmd, const TuneOptions& tune_options) {
  if (!a.file.empty()) throw InvalidArgument("give a record FILE or --model, not both");
  for (const char* o : {"--signal", "--time", "--record-rate-hz"}) {
    if (cmd.count(o) > 0)
      throw InvalidArgument(std::string(o) + " applies to a record, not --model");
  }
  if (a.pose_deg.empty() || !a.payload_kg) {
    throw InvalidArgument("tune --model needs --pose-deg and --payload-kg");
  }
  const PoseModelFile file = read_pose_model(a.model);
  const JointPose pose = parse_pose_deg(a.pose_deg);
  const ModePrediction p = file.model->predict(pose, *a.payload_kg);
  if (!a.allow_extrapolation) {
    check_prediction(
        p, "tune --model: at " + a.pose_deg + " deg and " + format_number(*a.payload_kg) + " kg");
  }
  const TuneResult t = tune(p.mode(), p.frequency_std_hz, p.damping_std, tune_options);
  std::string where = a.pose_deg + " deg, " + format_number(*a.payload_kg) + " kg";
  if (!a.report.empty()) {
    const std::string about =
        "Mode predicted by the " + std::string(file.model->kind()) + " model at " +
        html_escape(where) + ": " + fmt("%.4f", t.mode.frequency_hz) + " ± " +
        fmt("%.3g", t.frequency_std_hz) + " Hz, damping ratio " +
        fmt("%.5f", t.mode.damping_ratio) + " ± " + fmt("%.3g", t.damping_std) +
        (p.extrapolated ? " (extrapolated)" : "");
    write_output(a.report, tune_page(a.model, about, "", t));
  }
  if (a.format == Format::json) {
    nlohmann::ordered_json j;
    j["model"] = a.model;
    j["kind"] = std::string(file.model->kind());
    nlohmann::ordered_json q = nlohmann::ordered_json::array();
    for (double v : pose) q.push_back(v * 180.0 / std::numbers::pi);
    j["pose_deg"] = q;
    j["payload_kg"] = *a.payload_kg;
    j["extrapolated"] = p.extrapolated;
    write_output("", tune_json(std::move(j), t).dump(2) + "\n");
  } else {
    const std::string head = "model     " + a.model + " (" + std::string(file.model->kind()) +
                             ") at " + where + (p.extrapolated ? ", extrapolated" : "") + "\n";
    write_output("", tune_text(head, "predicted", t));
  }
}

}  // namespace

void register_tune(CLI::App& app) {
  auto args = std::make_shared<TuneArgs>();
  auto* cmd = app.add_subcommand(
      "tune",
      "From your own free-decay recording to a shaper: identifies the dominant mode (as "
      "settle identify), designs every shaper for it on the --sample-rate-hz command grid, "
      "scores each by its delay and its worst residual over the band f ± max(--margin, "
      "--sigma standard deviations) and the identified damping range, and recommends the "
      "shortest that stays within --vtol, with the reason. --report FILE.html shows the "
      "spectrum, the decay and its fit, and every shaper's curve. JSON: {\"mode\", "
      "\"band_hz\", \"damping_range\", \"shapers\": [{\"shaper\", \"impulses\", \"delay_s\", "
      "\"worst_residual\", \"worst_at_hz\", ...}], \"recommendation\": {\"shaper\", "
      "\"reason\"}, \"identify\": {...}}");
  cmd->add_option("file", args->file, "CSV record with a header row (or --model)");
  cmd->add_option("--model", args->model,
                  "Instead of a record: a pose model file (settle fit's output); the mode it "
                  "predicts at --pose-deg and --payload-kg, with its std, is tuned for");
  add_pose_option(*cmd, args->pose_deg, "with --model: the pose to tune for");
  add_payload_option(*cmd, args->payload_kg, "with --model");
  cmd->add_flag("--allow-extrapolation", args->allow_extrapolation,
                "With --model: tune for a prediction whose spread exceeds 25 % of its frequency "
                "(far outside the calibration) instead of refusing it");
  cmd->add_option("--signal", args->signal,
                  "Acceleration column (default: the first column that is not the time)");
  cmd->add_option("--time", args->time, "Time column [s] (default: time_s)");
  cmd->add_option("--record-rate-hz", args->record_rate_hz,
                  "Sample rate [Hz] of a uniformly sampled record without a time column");
  add_identify_options(*cmd, args->identify);
  cmd->add_option("--sample-rate-hz", args->sample_rate_hz,
                  "Command rate [Hz] the shapers are put on (0: continuous time)")
      ->capture_default_str();
  cmd->add_option("--margin", args->margin_percent,
                  "Band half-width at least this percentage of the frequency, in [0, 90]")
      ->capture_default_str();
  cmd->add_option("--sigma", args->sigma,
                  "Band at least this many standard deviations of the identification, in [0, 10]")
      ->capture_default_str();
  cmd->add_option("--vtol", args->vtol,
                  "Residual the recommendation keeps over the band, in [1e-5, 1); also the EI "
                  "family's and SI's tolerance")
      ->capture_default_str();
  cmd->add_option(
      "--shapers", args->shapers,
      "Designs compared, comma-separated (default: zv,zvd,zvdd,zvddd,mzv,ei,ei2,ei3,si)");
  cmd->add_option("--report", args->report, "Write an HTML report (inline SVG) to this file");
  add_format_option(*cmd, args->format);
  cmd->callback([args, cmd] {
    const IdentifyOptions options = to_identify_options(args->identify);
    options.validate();
    TuneOptions tune_options;
    if (!(args->margin_percent >= 0.0 && args->margin_percent <= 90.0))
      throw InvalidArgument("--margin " + format_number(args->margin_percent) +
                            " must be in [0, 90] %");
    tune_options.margin = args->margin_percent / 100.0;
    tune_options.sigma_factor = args->sigma;
    tune_options.vtol = args->vtol;
    tune_options.sample_rate_hz = args->sample_rate_hz;
    if (!args->shapers.empty()) tune_options.shapers = parse_kinds(args->shapers);
    tune_options.validate();
    if (!args->model.empty()) {
      tune_from_model(*args, *cmd, tune_options);
      return;
    }
    if (args->file.empty()) throw InvalidArgument("tune needs a record FILE, or --model");
    for (const char* o : {"--pose-deg", "--payload-kg", "--allow-extrapolation"}) {
      if (cmd->count(o) > 0) {
        throw InvalidArgument(std::string(o) + " applies to --model, not to a record");
      }
    }
    check_record_options(args->time, args->record_rate_hz, "--record-rate-hz");

    const CsvTable table = read_csv(args->file);
    const RecordColumns record =
        record_columns(table, args->time, args->record_rate_hz, args->signal, "--record-rate-hz");
    if (record.signals.size() != 1)
      throw InvalidArgument("tune takes one --signal column, not " +
                            std::to_string(record.signals.size()));
    const std::string& signal = record.signals.front();
    const std::vector<double>& x = table.column(signal);
    const IdentifyResult id = identify(record.time_s, x, options);
    if (!id.ok()) throw NoResult(table.source + ": " + id.message);
    const IdentifiedMode& m = *id.dominant();
    const TuneResult t = tune(Mode{m.frequency_hz, m.damping_ratio}, m.frequency_std_hz,
                              m.damping_std, tune_options);
    if (!args->report.empty()) {
      const std::string about = "Identified mode " + fmt("%.4f", t.mode.frequency_hz) + " ± " +
                                fmt("%.3g", t.frequency_std_hz) + " Hz, damping ratio " +
                                fmt("%.5f", t.mode.damping_ratio) + " ± " +
                                fmt("%.3g", t.damping_std) + " (" + html_escape(signal) +
                                ", decay " + fmt("%.3f", id.segment.start_s) + "–" +
                                fmt("%.3f", id.segment.end_s) + " s)";
      write_output(args->report, tune_page(table.source, about,
                                           record_figures(signal, record.time_s, x, id, t), t));
    }
    if (args->format == Format::json) {
      nlohmann::ordered_json j;
      j["record"] = table.source;
      j["signal"] = signal;
      j = tune_json(std::move(j), t);
      j["identify"] = nlohmann::ordered_json::parse(identify_result_to_json(id, -1));
      write_output("", j.dump(2) + "\n");
    } else {
      const std::string head = "record    " + table.source + ": " + signal + ", decay " +
                               fmt("%.4f", id.segment.start_s) + " .. " +
                               fmt("%.4f", id.segment.end_s) + " s\n";
      write_output("", tune_text(head, "dominant of " + std::to_string(id.modes.size()), t));
    }
  });
}

}  // namespace settle::cli
