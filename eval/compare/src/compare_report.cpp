#include "compare_report.hpp"

#include <algorithm>
#include <cmath>
#include <functional>
#include <sstream>

#include <fmt/format.h>

namespace safeland::compare {

namespace {

// Colour-blind friendly palette (Okabe-Ito, then extras).
const char* const kPaletteHex[] = {"#0072b2", "#e69f00", "#009e73", "#cc79a7", "#d55e00", "#56b4e9", "#8c6d1f", "#000000"};
constexpr std::size_t kPaletteSize = sizeof kPaletteHex / sizeof kPaletteHex[0];
// Colours of metric series (bars grouped by detector).
const char* const kMetricHex[] = {"#4c72b0", "#55a868", "#c44e52", "#8172b2"};

std::string num(double v, int decimals) {
  if (!std::isfinite(v)) return "n/a";
  return fmt::format("{:.{}f}", v, decimals);
}

std::string csvNum(double v) { return std::isfinite(v) ? fmt::format("{:.6g}", v) : std::string(); }

std::string csvField(const std::string& text) {
  if (text.find_first_of(",\"\n") == std::string::npos) return text;
  std::string out = "\"";
  for (char c : text) {
    if (c == '"') out += '"';
    out += c;
  }
  return out + "\"";
}

/// A step of 1, 2 or 5 times a power of ten giving about `target` intervals.
double niceStep(double range, int target) {
  if (!(range > 0) || !std::isfinite(range)) return 1.0;
  const double raw = range / target;
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  const double f = raw / mag;
  return (f <= 1 ? 1 : f <= 2 ? 2 : f <= 5 ? 5 : 10) * mag;
}

std::string tickLabel(double v, double step) {
  const int decimals = step >= 1 ? 0 : static_cast<int>(std::ceil(-std::log10(step) - 1e-9));
  return fmt::format("{:.{}f}", v, std::max(0, decimals));
}

/// One inline SVG chart: a plot area with axes, grid and ticks; marks are added by the callers.
class Chart {
 public:
  Chart(std::string id, std::string title, double width = 640, double height = 340)
      : id_(std::move(id)), title_(std::move(title)), w_(width), h_(height) {}

  void xRange(double lo, double hi, std::string label) { x0_ = lo, x1_ = hi > lo ? hi : lo + 1, xlabel_ = std::move(label); }
  void yRange(double lo, double hi, std::string label) { y0_ = lo, y1_ = hi > lo ? hi : lo + 1, ylabel_ = std::move(label); }
  double px(double x) const { return kLeft + (x - x0_) / (x1_ - x0_) * plotW(); }
  double py(double y) const { return kTop + (1.0 - (y - y0_) / (y1_ - y0_)) * plotH(); }
  double plotW() const { return w_ - kLeft - kRight; }
  double plotH() const { return h_ - kTop - kBottom; }
  std::ostringstream& marks() { return marks_; }

  void legend(const std::vector<std::pair<std::string, std::string>>& entries) { legend_ = entries; }
  /// Category labels on the x axis instead of numeric ticks.
  void categories(const std::vector<std::string>& names) { categories_ = names; }

  std::string str() const {
    std::ostringstream s;
    s << fmt::format(R"(<svg class="plot" id="{}" width="{}" height="{}" viewBox="0 0 {} {}" role="img" aria-label="{}">)", id_, w_,
                     h_ + legendHeight(), w_, h_ + legendHeight(), htmlEscape(title_));
    s << fmt::format(R"(<rect x="0" y="0" width="{}" height="{}" fill="#ffffff"/>)", w_, h_ + legendHeight());
    s << fmt::format(R"(<text x="{}" y="18" class="title">{}</text>)", w_ / 2, htmlEscape(title_));
    // y grid and ticks
    const double ys = niceStep(y1_ - y0_, 5);
    for (double y = std::ceil(y0_ / ys) * ys; y <= y1_ + ys * 1e-6; y += ys) {
      s << fmt::format(R"(<line x1="{:.1f}" y1="{:.1f}" x2="{:.1f}" y2="{:.1f}" class="grid"/>)", kLeft, py(y), w_ - kRight, py(y));
      s << fmt::format(R"(<text x="{:.1f}" y="{:.1f}" class="ytick">{}</text>)", kLeft - 6, py(y) + 4, tickLabel(y, ys));
    }
    if (categories_.empty()) {
      const double xs = niceStep(x1_ - x0_, 6);
      for (double x = std::ceil(x0_ / xs) * xs; x <= x1_ + xs * 1e-6; x += xs) {
        s << fmt::format(R"(<line x1="{:.1f}" y1="{:.1f}" x2="{:.1f}" y2="{:.1f}" class="grid"/>)", px(x), kTop, px(x), kTop + plotH());
        s << fmt::format(R"(<text x="{:.1f}" y="{:.1f}" class="xtick">{}</text>)", px(x), kTop + plotH() + 16, tickLabel(x, xs));
      }
    } else {
      for (std::size_t i = 0; i < categories_.size(); ++i)
        s << fmt::format(R"(<text x="{:.1f}" y="{:.1f}" class="xtick">{}</text>)", px(i + 0.5), kTop + plotH() + 16, htmlEscape(categories_[i]));
    }
    s << fmt::format(R"(<rect x="{}" y="{}" width="{:.1f}" height="{:.1f}" class="frame"/>)", kLeft, kTop, plotW(), plotH());
    s << fmt::format(R"(<text x="{:.1f}" y="{:.1f}" class="xlabel">{}</text>)", kLeft + plotW() / 2, h_ - 8, htmlEscape(xlabel_));
    s << fmt::format(R"svg(<text x="14" y="{:.1f}" class="ylabel" transform="rotate(-90 14 {:.1f})">{}</text>)svg", kTop + plotH() / 2,
                     kTop + plotH() / 2, htmlEscape(ylabel_));
    s << marks_.str();
    // legend below the plot, wrapped
    double lx = kLeft, ly = h_ + 14;
    for (const auto& [name, colour] : legend_) {
      const double item_w = 24 + 7.0 * name.size();
      if (lx + item_w > w_ - kRight && lx > kLeft) lx = kLeft, ly += 18;
      s << fmt::format(R"(<rect x="{:.1f}" y="{:.1f}" width="12" height="12" fill="{}"/>)", lx, ly - 10, colour);
      s << fmt::format(R"(<text x="{:.1f}" y="{:.1f}" class="legend">{}</text>)", lx + 16, ly, htmlEscape(name));
      lx += item_w;
    }
    s << "</svg>";
    return s.str();
  }

 private:
  double legendHeight() const {
    if (legend_.empty()) return 0;
    double lx = kLeft, rows = 1;
    for (const auto& entry : legend_) {
      const double item_w = 24 + 7.0 * entry.first.size();
      if (lx + item_w > w_ - kRight && lx > kLeft) lx = kLeft, ++rows;
      lx += item_w;
    }
    return 18 * rows + 6;
  }
  static constexpr double kLeft = 62, kRight = 18, kTop = 30, kBottom = 46;
  std::string id_, title_, xlabel_, ylabel_;
  double w_, h_, x0_ = 0, x1_ = 1, y0_ = 0, y1_ = 1;
  std::ostringstream marks_;
  std::vector<std::pair<std::string, std::string>> legend_;
  std::vector<std::string> categories_;
};

/// Bars grouped by detector: one bar per metric. NaN values draw no bar (and say n/a).
std::string groupedBars(const std::string& id, const std::string& title, const std::string& ylabel,
                        const std::vector<DetectorReport>& detectors, const std::vector<std::string>& metric_names,
                        const std::function<std::vector<double>(const DetectorSummary&)>& values, double y_max, int decimals) {
  Chart chart(id, title);
  std::vector<std::string> names;
  double top = y_max;
  for (const auto& d : detectors) {
    names.push_back(d.name);
    for (double v : values(d.summary))
      if (std::isfinite(v)) top = std::max(top, v);
  }
  chart.categories(names);
  chart.xRange(0, std::max<std::size_t>(1, detectors.size()), "");
  chart.yRange(0, top > 0 ? top * (y_max > 0 && top <= y_max ? 1.0 : 1.1) : 1.0, ylabel);
  const std::size_t m = metric_names.size();
  const double group_w = 0.8, bar_w = group_w / m;
  for (std::size_t i = 0; i < detectors.size(); ++i) {
    const auto v = values(detectors[i].summary);
    for (std::size_t k = 0; k < m && k < v.size(); ++k) {
      const double x = i + 0.1 + k * bar_w;
      if (!std::isfinite(v[k])) {
        chart.marks() << fmt::format(R"(<text x="{:.1f}" y="{:.1f}" class="na">n/a</text>)", chart.px(x + bar_w / 2), chart.py(0) - 4);
        continue;
      }
      const double y = chart.py(v[k]), base = chart.py(0);
      chart.marks() << fmt::format(R"(<rect class="bar" x="{:.1f}" y="{:.1f}" width="{:.1f}" height="{:.1f}" fill="{}"><title>{}: {} = {}</title></rect>)",
                                   chart.px(x), y, chart.px(x + bar_w) - chart.px(x) - 1, std::max(0.0, base - y), kMetricHex[k % 4],
                                   htmlEscape(detectors[i].name), htmlEscape(metric_names[k]), num(v[k], decimals));
      chart.marks() << fmt::format(R"(<text x="{:.1f}" y="{:.1f}" class="value">{}</text>)", chart.px(x + bar_w / 2), y - 3, num(v[k], decimals));
    }
  }
  std::vector<std::pair<std::string, std::string>> legend;
  for (std::size_t k = 0; k < m; ++k) legend.emplace_back(metric_names[k], kMetricHex[k % 4]);
  chart.legend(legend);
  return chart.str();
}

std::vector<std::pair<std::string, std::string>> detectorLegend(const std::vector<DetectorReport>& detectors) {
  std::vector<std::pair<std::string, std::string>> legend;
  for (std::size_t i = 0; i < detectors.size(); ++i) legend.emplace_back(detectors[i].name, detectorColourHex(i));
  return legend;
}

std::string latencyCdf(const std::vector<DetectorReport>& detectors) {
  Chart chart("latency_cdf", "Latency distribution (share of frames at most x ms)");
  double hi = 0;
  for (const auto& d : detectors)
    for (double v : d.latencies_ms)
      if (std::isfinite(v)) hi = std::max(hi, v);
  chart.xRange(0, hi > 0 ? hi * 1.05 : 1, "detector latency per frame [ms]");
  chart.yRange(0, 1, "share of frames");
  for (std::size_t i = 0; i < detectors.size(); ++i) {
    std::vector<double> v;
    for (double x : detectors[i].latencies_ms)
      if (std::isfinite(x)) v.push_back(x);
    if (v.empty()) continue;
    std::sort(v.begin(), v.end());
    // At most ~400 points per curve keep the file small.
    const std::size_t stride = std::max<std::size_t>(1, v.size() / 400);
    std::string points = fmt::format("{:.1f},{:.1f} ", chart.px(v.front()), chart.py(0));
    for (std::size_t k = 0; k < v.size(); k += stride)
      points += fmt::format("{:.1f},{:.1f} ", chart.px(v[k]), chart.py(static_cast<double>(k + 1) / v.size()));
    points += fmt::format("{:.1f},{:.1f}", chart.px(v.back()), chart.py(1.0));
    chart.marks() << fmt::format(R"(<polyline class="series" fill="none" stroke="{}" stroke-width="2" points="{}"/>)", detectorColourHex(i), points);
  }
  chart.legend(detectorLegend(detectors));
  return chart.str();
}

std::string diameterScatter(const std::vector<DetectorReport>& detectors) {
  Chart chart("diameter_scatter", "Reported vs ground-truth zone diameter");
  double hi = 0;
  for (const auto& d : detectors)
    for (const auto& [est, gt] : d.diameters)
      if (std::isfinite(est) && std::isfinite(gt)) hi = std::max({hi, est, gt});
  hi = hi > 0 ? hi * 1.05 : 1;
  chart.xRange(0, hi, "ground-truth free diameter at the zone centre [m]");
  chart.yRange(0, hi, "reported diameter [m]");
  chart.marks() << fmt::format(R"(<line x1="{:.1f}" y1="{:.1f}" x2="{:.1f}" y2="{:.1f}" class="diagonal"/>)", chart.px(0), chart.py(0), chart.px(hi), chart.py(hi));
  for (std::size_t i = 0; i < detectors.size(); ++i) {
    const auto& pts = detectors[i].diameters;
    const std::size_t stride = std::max<std::size_t>(1, pts.size() / 600);
    for (std::size_t k = 0; k < pts.size(); k += stride) {
      if (!std::isfinite(pts[k].first) || !std::isfinite(pts[k].second)) continue;
      chart.marks() << fmt::format(R"(<circle class="pt" cx="{:.1f}" cy="{:.1f}" r="2.5" fill="{}" fill-opacity="0.6"/>)", chart.px(pts[k].second),
                                   chart.py(std::min(pts[k].first, hi)), detectorColourHex(i));
    }
  }
  auto legend = detectorLegend(detectors);
  legend.emplace_back("reported = true", "#999999");
  chart.legend(legend);
  return chart.str();
}

std::string recallTimeline(const std::vector<DetectorReport>& detectors) {
  Chart chart("recall_timeline", "Recall of ground-truth free regions per frame");
  std::size_t n = 0;
  for (const auto& d : detectors) n = std::max(n, d.recall_per_frame.size());
  chart.xRange(0, std::max<std::size_t>(1, n > 0 ? n - 1 : 1), "frame");
  chart.yRange(0, 1, "recall");
  for (std::size_t i = 0; i < detectors.size(); ++i) {
    const auto& r = detectors[i].recall_per_frame;
    // Runs of defined values become polylines; frames without regions break the line.
    const std::size_t stride = std::max<std::size_t>(1, r.size() / 800);
    std::string points;
    int count = 0;
    auto flush = [&]() {
      if (count == 1) {  // an isolated frame: a dot
        const auto comma = points.find(',');
        chart.marks() << fmt::format(R"(<circle class="series" cx="{}" cy="{}" r="1.5" fill="{}"/>)", points.substr(0, comma),
                                     points.substr(comma + 1, points.find(' ') - comma - 1), detectorColourHex(i));
      } else if (count > 1)
        chart.marks() << fmt::format(R"(<polyline class="series" fill="none" stroke="{}" stroke-width="1.5" points="{}"/>)", detectorColourHex(i), points);
      points.clear();
      count = 0;
    };
    for (std::size_t k = 0; k < r.size(); k += stride) {
      if (!std::isfinite(r[k])) {
        flush();
        continue;
      }
      points += fmt::format("{:.1f},{:.1f} ", chart.px(static_cast<double>(k)), chart.py(r[k]));
      ++count;
    }
    flush();
  }
  chart.legend(detectorLegend(detectors));
  return chart.str();
}

/// Index of the best finite value (largest or smallest), -1 when none or when all are equal.
int bestIndex(const std::vector<double>& v, bool larger_is_better) {
  int best = -1;
  for (std::size_t i = 0; i < v.size(); ++i) {
    if (!std::isfinite(v[i])) continue;
    if (best < 0 || (larger_is_better ? v[i] > v[best] : v[i] < v[best])) best = static_cast<int>(i);
  }
  if (best >= 0 && std::count_if(v.begin(), v.end(), [&](double x) { return x == v[best]; }) == static_cast<long>(v.size())) return -1;
  return best;
}

struct Column {
  std::string header;
  std::string tooltip;
  std::function<double(const DetectorSummary&)> value;
  int decimals;
  int better;  // +1 larger is better, -1 smaller, 0 neither
};

std::vector<Column> metricColumns() {
  return {
      {"frames", "frames the detector ran on", [](const DetectorSummary& s) { return static_cast<double>(s.frames); }, 0, 0},
      {"failures", "frames where the detector returned an error", [](const DetectorSummary& s) { return static_cast<double>(s.failures); }, 0, -1},
      {"zones / frame", "mean number of reported zones per scored frame", [](const DetectorSummary& s) { return s.zones_per_frame; }, 2, 0},
      {"precision", "free share of the reported zone area", [](const DetectorSummary& s) { return s.precision; }, 3, 1},
      {"clean zones", "share of zones whose disc is at least 99 % free", [](const DetectorSummary& s) { return s.clean_zone_rate; }, 3, 1},
      {"recall", "share of ground-truth free regions (>= min area) containing a zone centre", [](const DetectorSummary& s) { return s.recall; }, 3, 1},
      {"recall (area)", "recalled region area / region area", [](const DetectorSummary& s) { return s.recall_area; }, 3, 1},
      {"diam. err mean %", "mean |D - D_gt| / D_gt over zones centred in free space", [](const DetectorSummary& s) { return s.diameter_error_mean_pct; }, 1, -1},
      {"diam. err median %", "median |D - D_gt| / D_gt", [](const DetectorSummary& s) { return s.diameter_error_median_pct; }, 1, -1},
      {"diam. bias m", "mean D - D_gt (positive: zones larger than the free space)", [](const DetectorSummary& s) { return s.diameter_bias_m; }, 2, 0},
      {"area err mean %", "mean |A - A_gt| / A_gt", [](const DetectorSummary& s) { return s.area_error_mean_pct; }, 1, -1},
      {"zones on obstacle", "zones whose centre is not ground-truth free", [](const DetectorSummary& s) { return static_cast<double>(s.zones_on_obstacle); }, 0, -1},
      {"latency median ms", "median detector time per frame", [](const DetectorSummary& s) { return s.latency_median_ms; }, 2, -1},
      {"latency p99 ms", "99th percentile detector time per frame", [](const DetectorSummary& s) { return s.latency_p99_ms; }, 2, -1},
  };
}

const char* kStyle = R"(
body { font-family: system-ui, -apple-system, "Segoe UI", sans-serif; margin: 24px; color: #222; background: #fafafa; }
h1 { font-size: 22px; margin-bottom: 4px; } h2 { font-size: 18px; margin-top: 28px; }
.meta { color: #555; font-size: 13px; } .meta code { background: #eee; padding: 1px 4px; }
table { border-collapse: collapse; font-size: 13px; background: #fff; margin: 8px 0; }
th, td { border: 1px solid #ccc; padding: 4px 8px; text-align: right; }
th { background: #eef; } td.name, th.name { text-align: left; } td.params { text-align: left; font-family: monospace; font-size: 12px; max-width: 360px; }
td.best { font-weight: bold; background: #e6f4e6; }
.swatch { display: inline-block; width: 10px; height: 10px; margin-right: 6px; }
.scroll { overflow-x: auto; max-width: 100%; }
.plots { display: flex; flex-wrap: wrap; gap: 16px; }
svg.plot { background: #fff; border: 1px solid #ddd; }
svg .title { font-size: 14px; font-weight: bold; text-anchor: middle; }
svg .xtick { font-size: 11px; text-anchor: middle; } svg .ytick { font-size: 11px; text-anchor: end; }
svg .xlabel, svg .ylabel { font-size: 12px; text-anchor: middle; } svg .legend { font-size: 12px; }
svg .value { font-size: 10px; text-anchor: middle; } svg .na { font-size: 10px; text-anchor: middle; fill: #999; }
svg .grid { stroke: #e4e4e4; stroke-width: 1; } svg .frame { fill: none; stroke: #888; }
svg .diagonal { stroke: #999; stroke-dasharray: 4 3; }
dl dt { font-weight: bold; margin-top: 6px; } dl dd { margin-left: 16px; }
img.sample { max-width: 100%; border: 1px solid #ccc; }
)";

// Records what the browser laid out, for the headless browser test; changes nothing on the page.
const char* kRenderCheck = R"(<script>
(function () {
  var svgs = document.querySelectorAll('svg.plot'), visible = 0, marks = 0;
  for (var i = 0; i < svgs.length; ++i) {
    var r = svgs[i].getBoundingClientRect();
    if (r.width > 100 && r.height > 100) ++visible;
    marks += svgs[i].querySelectorAll('.bar, .series, .pt').length;
  }
  var rows = document.querySelectorAll('#metrics tbody tr'), shown = 0;
  for (var k = 0; k < rows.length; ++k) if (rows[k].getBoundingClientRect().height > 0) ++shown;
  document.body.setAttribute('data-render-check',
      'svgs=' + svgs.length + ' visible=' + visible + ' marks=' + marks + ' rows=' + rows.length + ' rows_visible=' + shown);
})();
</script>)";

std::string summaryTable(const std::string& id, const std::vector<std::string>& first_cols_head,
                         const std::vector<std::vector<std::string>>& first_cols, const std::vector<const DetectorSummary*>& rows,
                         const std::vector<std::string>& row_keys, const std::vector<int>& colour_index) {
  const auto columns = metricColumns();
  std::ostringstream s;
  s << "<table id=\"" << id << "\"><thead><tr>";
  for (const auto& h : first_cols_head) s << "<th class=\"name\">" << htmlEscape(h) << "</th>";
  for (const auto& c : columns) s << "<th title=\"" << htmlEscape(c.tooltip) << "\">" << htmlEscape(c.header) << "</th>";
  s << "</tr></thead><tbody>";
  std::vector<int> best(columns.size(), -1);
  for (std::size_t c = 0; c < columns.size(); ++c) {
    if (columns[c].better == 0 || rows.size() < 2) continue;
    std::vector<double> v;
    for (const auto* r : rows) v.push_back(columns[c].value(*r));
    best[c] = bestIndex(v, columns[c].better > 0);
  }
  for (std::size_t i = 0; i < rows.size(); ++i) {
    s << "<tr data-detector=\"" << htmlEscape(row_keys[i]) << "\">";
    for (std::size_t k = 0; k < first_cols[i].size(); ++k) {
      const bool params = first_cols_head[k] == "parameters";
      s << "<td class=\"" << (params ? "params" : "name") << "\">";
      if (k == 0 && colour_index[i] >= 0) s << "<span class=\"swatch\" style=\"background:" << detectorColourHex(colour_index[i]) << "\"></span>";
      s << htmlEscape(first_cols[i][k]) << "</td>";
    }
    for (std::size_t c = 0; c < columns.size(); ++c)
      s << "<td" << (best[c] == static_cast<int>(i) ? " class=\"best\"" : "") << ">" << num(columns[c].value(*rows[i]), columns[c].decimals) << "</td>";
    s << "</tr>";
  }
  s << "</tbody></table>";
  return s.str();
}

}  // namespace

const char* detectorColourHex(std::size_t index) { return kPaletteHex[index % kPaletteSize]; }

void detectorColourBgr(std::size_t index, int& b, int& g, int& r) {
  const char* hex = detectorColourHex(index);
  const unsigned long v = std::stoul(hex + 1, nullptr, 16);
  r = static_cast<int>((v >> 16) & 0xff);
  g = static_cast<int>((v >> 8) & 0xff);
  b = static_cast<int>(v & 0xff);
}

std::string htmlEscape(const std::string& text) {
  std::string out;
  out.reserve(text.size());
  for (char c : text) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      case '\'': out += "&#39;"; break;
      default: out += c;
    }
  }
  return out;
}

std::string base64(const std::vector<unsigned char>& bytes) {
  static const char* kAlphabet = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((bytes.size() + 2) / 3 * 4);
  std::size_t i = 0;
  for (; i + 2 < bytes.size(); i += 3) {
    const unsigned v = (bytes[i] << 16) | (bytes[i + 1] << 8) | bytes[i + 2];
    out += kAlphabet[(v >> 18) & 63], out += kAlphabet[(v >> 12) & 63], out += kAlphabet[(v >> 6) & 63], out += kAlphabet[v & 63];
  }
  if (i + 1 == bytes.size()) {
    const unsigned v = bytes[i] << 16;
    out += kAlphabet[(v >> 18) & 63], out += kAlphabet[(v >> 12) & 63], out += "==";
  } else if (i + 2 == bytes.size()) {
    const unsigned v = (bytes[i] << 16) | (bytes[i + 1] << 8);
    out += kAlphabet[(v >> 18) & 63], out += kAlphabet[(v >> 12) & 63], out += kAlphabet[(v >> 6) & 63], out += '=';
  }
  return out;
}

std::string renderHtml(const ReportData& data) {
  std::ostringstream s;
  s << "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>" << htmlEscape(data.title) << "</title><style>" << kStyle
    << "</style></head>\n<body>\n";
  s << "<h1>" << htmlEscape(data.title) << "</h1>\n<p class=\"meta\">pipeline <code>" << htmlEscape(data.pipeline_file) << "</code> &middot; source "
    << htmlEscape(data.source) << " &middot; " << data.frames << " frames (" << htmlEscape(data.stop_reason) << ") &middot; generated "
    << htmlEscape(data.generated_utc) << "<br>command <code>" << htmlEscape(data.command_line) << "</code>";
  if (!data.scenarios.empty()) {
    s << "<br>scenarios:";
    for (const auto& sc : data.scenarios) s << " <code>" << htmlEscape(sc) << "</code>";
  }
  s << "</p>\n";

  // Main table.
  s << "<h2>Results per detector</h2>\n";
  std::vector<std::vector<std::string>> first;
  std::vector<const DetectorSummary*> rows;
  std::vector<std::string> keys;
  std::vector<int> colours;
  for (std::size_t i = 0; i < data.detectors.size(); ++i) {
    const auto& d = data.detectors[i];
    first.push_back({d.name, d.plugin, d.params.empty() ? "(defaults)" : d.params});
    rows.push_back(&d.summary);
    keys.push_back(d.name);
    colours.push_back(static_cast<int>(i));
  }
  s << "<div class=\"scroll\">" << summaryTable("metrics", {"detector", "plugin", "parameters"}, first, rows, keys, colours) << "</div>\n";
  s << "<p class=\"meta\">Best value of each column in bold (where larger or smaller is better). Hover a header for its definition.</p>\n";

  // Plots.
  s << "<h2>Plots</h2>\n<div class=\"plots\">\n";
  s << groupedBars("quality", "Zone quality against ground truth", "share", data.detectors,
                   {"precision", "clean zones", "recall", "recall (area)"},
                   [](const DetectorSummary& x) { return std::vector<double>{x.precision, x.clean_zone_rate, x.recall, x.recall_area}; }, 1.0, 2)
    << "\n";
  s << groupedBars("latency", "Detector latency per frame", "ms", data.detectors, {"median", "99th percentile"},
                   [](const DetectorSummary& x) { return std::vector<double>{x.latency_median_ms, x.latency_p99_ms}; }, 0.0, 1)
    << "\n";
  s << groupedBars("size_error", "Zone size error", "mean |error| [%]", data.detectors, {"diameter", "area"},
                   [](const DetectorSummary& x) { return std::vector<double>{x.diameter_error_mean_pct, x.area_error_mean_pct}; }, 0.0, 1)
    << "\n";
  s << diameterScatter(data.detectors) << "\n";
  s << latencyCdf(data.detectors) << "\n";
  s << recallTimeline(data.detectors) << "\n";
  s << "</div>\n";

  if (!data.per_scenario.empty()) {
    s << "<h2>Per scenario</h2>\n";
    std::vector<std::vector<std::string>> sfirst;
    std::vector<const DetectorSummary*> srows;
    std::vector<std::string> skeys;
    std::vector<int> scolours;
    for (const auto& row : data.per_scenario) {
      sfirst.push_back({row.detector, row.scenario});
      srows.push_back(&row.summary);
      skeys.push_back(row.scenario + "/" + row.detector);
      int colour = -1;
      for (std::size_t i = 0; i < data.detectors.size(); ++i)
        if (data.detectors[i].name == row.detector) colour = static_cast<int>(i);
      scolours.push_back(colour);
    }
    s << "<div class=\"scroll\">" << summaryTable("per_scenario", {"detector", "scenario"}, sfirst, srows, skeys, scolours) << "</div>\n";
  }

  if (!data.sample_jpeg_base64.empty()) {
    s << "<h2>Sample frame</h2>\n<p class=\"meta\">" << htmlEscape(data.sample_caption) << "</p>\n<img class=\"sample\" alt=\"sample frame\" src=\"data:image/jpeg;base64,"
      << data.sample_jpeg_base64 << "\">\n";
  }

  s << "<h2>Definitions</h2>\n<dl>\n"
    << "<dt>ground-truth free mask</dt><dd>GroundTruth::free_mask of the source's truth stream: 255 where the ground is free of obstacles and objects. The image border counts as not free.</dd>\n"
    << "<dt>free radius at a pixel</dt><dd>distance transform of the free mask (Euclidean, to the nearest non-free pixel centre) minus half a pixel.</dd>\n"
    << "<dt>precision</dt><dd>free pixels inside the union of the reported zone discs over all pixels of that union (clipped to the image), summed over frames. For a nadir camera over flat ground pixels are proportional to ground area.</dd>\n"
    << "<dt>clean zones</dt><dd>share of zones whose own disc is at least 99 % free (disc parts outside the image count as not free).</dd>\n"
    << "<dt>ground-truth free regions</dt><dd>maximal inscribed circles of the free mask, picked largest first, none overlapping a picked one, while their area is at least "
    << num(data.min_region_m2, 1) << " m&sup2; (metres per pixel from the ground truth).</dd>\n"
    << "<dt>recall</dt><dd>share of those regions that contain the centre of at least one reported zone, summed over frames; <em>recall (area)</em> weighs each region by its area.</dd>\n"
    << "<dt>diameter / area error</dt><dd>for each zone whose centre is free: D_gt = 2 &times; free radius at the centre &times; metres per pixel, A_gt = &pi; (D_gt / 2)&sup2;; error = |D - D_gt| / D_gt. Zones centred on an obstacle are counted apart. The ground truth has no safety margin, so a detector that keeps one reports smaller zones (negative bias).</dd>\n"
    << "<dt>latency</dt><dd>the runner's wall-clock time of the detector stage per frame (FrameRecord::timings); median and 99th percentile with linear interpolation.</dd>\n"
    << "</dl>\n";
  s << kRenderCheck << "\n</body></html>\n";
  return s.str();
}

std::string renderSummaryCsv(const ReportData& data) {
  std::ostringstream s;
  s << "scenario,detector,plugin,params,frames,failures,scored_frames,zones,zones_per_frame,precision,clean_zone_rate,gt_regions,"
       "regions_recalled,recall,recall_area,sized_zones,zones_on_obstacle,diameter_error_mean_pct,diameter_error_median_pct,"
       "diameter_bias_m,area_error_mean_pct,area_error_median_pct,latency_median_ms,latency_p99_ms,latency_mean_ms,latency_max_ms\n";
  auto row = [&](const std::string& scenario, const std::string& name, const std::string& plugin, const std::string& params,
                 const DetectorSummary& x) {
    s << csvField(scenario) << ',' << csvField(name) << ',' << csvField(plugin) << ',' << csvField(params) << ',' << x.frames << ','
      << x.failures << ',' << x.scored_frames << ',' << x.zones << ',' << csvNum(x.zones_per_frame) << ',' << csvNum(x.precision) << ','
      << csvNum(x.clean_zone_rate) << ',' << x.regions << ',' << x.regions_recalled << ',' << csvNum(x.recall) << ','
      << csvNum(x.recall_area) << ',' << x.sized_zones << ',' << x.zones_on_obstacle << ',' << csvNum(x.diameter_error_mean_pct) << ','
      << csvNum(x.diameter_error_median_pct) << ',' << csvNum(x.diameter_bias_m) << ',' << csvNum(x.area_error_mean_pct) << ','
      << csvNum(x.area_error_median_pct) << ',' << csvNum(x.latency_median_ms) << ',' << csvNum(x.latency_p99_ms) << ','
      << csvNum(x.latency_mean_ms) << ',' << csvNum(x.latency_max_ms) << '\n';
  };
  for (const auto& d : data.detectors) row("all", d.name, d.plugin, d.params, d.summary);
  for (const auto& r : data.per_scenario) {
    std::string plugin, params;
    for (const auto& d : data.detectors)
      if (d.name == r.detector) plugin = d.plugin, params = d.params;
    row(r.scenario, r.detector, plugin, params, r.summary);
  }
  return s.str();
}

}  // namespace safeland::compare
