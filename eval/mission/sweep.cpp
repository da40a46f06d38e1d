#include "sweep.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <sstream>
#include <stdexcept>

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>

#include <safeland/input_files.hpp>
#include <safeland/output_paths.hpp>
#include <safeland/yaml_checks.hpp>

namespace safeland::eval {

namespace fs = std::filesystem;

namespace {

constexpr std::size_t kMaxPoints = 10000;

[[noreturn]] void fail(const std::string& path, const YAML::Node& at, const std::string& message) {
  throw std::runtime_error(at.Mark().is_null() ? fmt::format("{}: {}", path, message)
                                               : fmt::format("{}:{}:{}: {}", path, at.Mark().line + 1, at.Mark().column + 1, message));
}

std::vector<std::string> scalars(const std::string& path, const YAML::Node& node, const std::string& key) {
  if (!node.IsSequence() || node.size() == 0) fail(path, node, fmt::format("'{}' must be a non-empty list", key));
  std::vector<std::string> out;
  for (const YAML::Node& item : node) {
    if (!item.IsScalar()) fail(path, item, fmt::format("'{}' holds a value that is not a scalar", key));
    out.push_back(item.Scalar());
  }
  return out;
}

std::string htmlEscape(const std::string& s) {
  std::string out;
  for (char c : s) {
    if (c == '<') out += "&lt;";
    else if (c == '>') out += "&gt;";
    else if (c == '&') out += "&amp;";
    else if (c == '"') out += "&quot;";
    else out += c;
  }
  return out;
}

// One line chart as inline SVG: x positions are the parameter's values in grid order (evenly spaced,
// labelled with the value), one polyline per pipeline.
std::string lineChart(const std::string& title, const std::string& y_label, const std::vector<std::string>& x_labels,
                      const std::vector<std::pair<std::string, std::vector<double>>>& lines) {
  constexpr double kW = 440, kH = 250, kLeft = 56, kRight = 16, kTop = 28, kBottom = 44;
  double y0 = 1e300, y1 = -1e300;
  for (const auto& [name, ys] : lines)
    for (double y : ys)
      if (std::isfinite(y)) y0 = std::min(y0, y), y1 = std::max(y1, y);
  if (y0 > y1) y0 = 0, y1 = 1;
  if (y1 - y0 < 1e-9) y0 -= 1, y1 += 1;
  const double pad = 0.08 * (y1 - y0);
  y0 -= pad, y1 += pad;
  const auto px = [&](std::size_t i) { return kLeft + (x_labels.size() > 1 ? i * (kW - kLeft - kRight) / (x_labels.size() - 1) : 0.5 * (kW - kLeft - kRight)); };
  const auto py = [&](double y) { return kTop + (1.0 - (y - y0) / (y1 - y0)) * (kH - kTop - kBottom); };
  static const char* const kColours[] = {"#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b"};
  std::ostringstream s;
  s << fmt::format(R"svg(<svg width="{}" height="{}" viewBox="0 0 {} {}" role="img" aria-label="{}">)svg", kW, kH, kW, kH, htmlEscape(title));
  s << fmt::format(R"svg(<text x="{}" y="16" font-size="13" font-weight="bold">{}</text>)svg", kLeft, htmlEscape(title));
  s << fmt::format(R"svg(<rect x="{}" y="{}" width="{}" height="{}" fill="none" stroke="#888"/>)svg", kLeft, kTop, kW - kLeft - kRight, kH - kTop - kBottom);
  for (int k = 0; k <= 4; ++k) {
    const double y = y0 + (y1 - y0) * k / 4.0;
    s << fmt::format(R"svg(<line x1="{}" x2="{}" y1="{:.1f}" y2="{:.1f}" stroke="#eee"/><text x="{}" y="{:.1f}" font-size="10" text-anchor="end">{:.3g}</text>)svg",
                     kLeft, kW - kRight, py(y), py(y), kLeft - 4, py(y) + 3, y);
  }
  for (std::size_t i = 0; i < x_labels.size(); ++i)
    s << fmt::format(R"svg(<text x="{:.1f}" y="{}" font-size="10" text-anchor="middle">{}</text>)svg", px(i), kH - kBottom + 14, htmlEscape(x_labels[i]));
  s << fmt::format(R"svg(<text x="12" y="{:.1f}" font-size="11" transform="rotate(-90 12 {:.1f})" text-anchor="middle">{}</text>)svg",
                   kTop + 0.5 * (kH - kTop - kBottom), kTop + 0.5 * (kH - kTop - kBottom), htmlEscape(y_label));
  for (std::size_t l = 0; l < lines.size(); ++l) {
    const char* colour = kColours[l % 6];
    std::string points;
    for (std::size_t i = 0; i < lines[l].second.size(); ++i)
      if (std::isfinite(lines[l].second[i])) points += fmt::format("{:.1f},{:.1f} ", px(i), py(lines[l].second[i]));
    s << fmt::format(R"svg(<polyline fill="none" stroke="{}" stroke-width="2" points="{}"/>)svg", colour, points);
    for (std::size_t i = 0; i < lines[l].second.size(); ++i)
      if (std::isfinite(lines[l].second[i]))
        s << fmt::format(R"svg(<circle cx="{:.1f}" cy="{:.1f}" r="3" fill="{}"><title>{}: {:.3g}</title></circle>)svg", px(i),
                         py(lines[l].second[i]), colour, htmlEscape(lines[l].first), lines[l].second[i]);
    s << fmt::format(R"svg(<text x="{}" y="{}" font-size="10" fill="{}">{}</text>)svg", kLeft + 6 + 110 * l, kH - 8, colour, htmlEscape(lines[l].first));
  }
  s << "</svg>";
  return s.str();
}

}  // namespace

SweepStudy readSweepStudy(const std::string& path) {
  std::string text;
  if (const Status read = readRegularFile(path, kMaxPipelineFileBytes, "sweep study", text); !read.isOk())
    throw std::runtime_error(read.message());
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw std::runtime_error(fmt::format("{}:{}:{}: {}", path, e.mark.line + 1, e.mark.column + 1, e.msg));
  }
  checkYamlStructure(root, [&](const YAML::Node& at, const std::string& message) { fail(path, at, message); });
  if (!root.IsMap()) fail(path, root, "a sweep study is a mapping with pipelines, seeds, args and grid");
  for (auto it = root.begin(); it != root.end(); ++it) {
    const std::string key = it->first.Scalar();
    if (key != "pipelines" && key != "seeds" && key != "args" && key != "grid")
      fail(path, it->first, fmt::format("unknown key '{}' (pipelines, seeds, args, grid)", key));
  }
  SweepStudy study;
  if (!root["pipelines"]) fail(path, root, "'pipelines' is missing");
  const fs::path base = fs::absolute(path).parent_path();
  for (const std::string& p : scalars(path, root["pipelines"], "pipelines"))
    study.pipelines.push_back(fs::path(p).is_absolute() ? p : (base / p).lexically_normal().string());
  if (!root["seeds"] || !root["seeds"].IsScalar()) fail(path, root, "'seeds' must be a seed list such as 1-40");
  study.seeds = root["seeds"].Scalar();
  try {
    parseSeedList(study.seeds);
  } catch (const std::invalid_argument& e) {
    fail(path, root["seeds"], e.what());
  }
  if (root["args"]) study.args = scalars(path, root["args"], "args");
  for (const std::string& a : study.args)
    if (a == "--csv" || a == "--markdown" || a == "--resume" || a == "--shard" || a == "--seeds" || a == "-n" || a == "--first-seed")
      fail(path, root["args"], fmt::format("'{}' in args is set by the sweep", a));
  const YAML::Node grid = root["grid"];
  if (!grid || !grid.IsMap() || grid.size() == 0) fail(path, grid ? grid : root, "'grid' must map stage.param to a list of values");
  std::size_t points = 1;
  for (auto it = grid.begin(); it != grid.end(); ++it) {
    const std::string name = it->first.Scalar();
    if (name.find('.') == std::string::npos || name.find('=') != std::string::npos)
      fail(path, it->first, fmt::format("grid key '{}' is not stage.param", name));
    study.grid.emplace_back(name, scalars(path, it->second, "grid." + name));
    points *= study.grid.back().second.size();
    if (points > kMaxPoints) fail(path, it->first, fmt::format("the grid has more than {} points", kMaxPoints));
  }
  return study;
}

std::vector<SweepPoint> expandGrid(const SweepStudy& study) {
  std::vector<SweepPoint> points{{}};
  for (const auto& [name, values] : study.grid) {
    std::vector<SweepPoint> next;
    for (const auto& point : points)
      for (const auto& value : values) {
        SweepPoint p = point;
        p.emplace_back(name, value);
        next.push_back(std::move(p));
      }
    points = std::move(next);
  }
  return points;
}

std::string pointCsv(const std::string& out_dir, std::size_t index) { return (fs::path(out_dir) / fmt::format("point-{}.csv", index)).string(); }

std::vector<std::string> pointArguments(const SweepStudy& study, const SweepPoint& point, std::size_t index, const std::string& out_dir) {
  std::vector<std::string> args = study.pipelines;
  args.push_back("--seeds");
  args.push_back(study.seeds);
  args.insert(args.end(), study.args.begin(), study.args.end());
  for (const auto& [name, value] : point) {
    args.push_back("--set");
    args.push_back(name + "=" + value);
  }
  args.push_back("--csv");
  args.push_back(pointCsv(out_dir, index));
  args.push_back("--markdown");
  args.push_back((fs::path(out_dir) / fmt::format("point-{}.md", index)).string());
  return args;
}

std::string writeSweepReport(const SweepStudy& study, const std::vector<SweepPoint>& points, const std::string& out_dir) {
  // Every point's rows; the pipelines' labels as eval-mission names them (file stems).
  std::vector<std::string> labels;
  for (const auto& p : study.pipelines) labels.push_back(fs::path(p).stem().string());
  std::vector<std::vector<MissionRow>> rows(points.size());
  std::vector<bool> present(points.size(), false);
  for (std::size_t i = 0; i < points.size(); ++i) {
    if (!fs::exists(pointCsv(out_dir, i))) continue;
    rows[i] = readMissionCsv(pointCsv(out_dir, i));
    present[i] = true;
  }
  std::ostringstream csv, md;
  csv << "point";
  md << "| point |";
  for (const auto& [name, values] : study.grid) csv << "," << name, md << " " << name << " |";
  csv << ",pipeline,scenarios,safe,safe_pct,unsafe,aborts,not_landed,errors,mean_time_to_land_s,median_time_to_land_s\n";
  md << " pipeline | scenarios | safe landings | unsafe | aborts | not landed | errors | mean time to land | median |\n|---|";
  for (std::size_t k = 0; k < study.grid.size(); ++k) md << "---|";
  md << "---|---|---|---|---|---|---|---|---|\n";
  for (std::size_t i = 0; i < points.size(); ++i)
    for (const auto& label : labels) {
      std::string values_csv, values_md;
      for (const auto& [name, value] : points[i]) values_csv += "," + value, values_md += " " + value + " |";
      if (!present[i]) {
        md << fmt::format("| {} |{} {} | missing: {} not written |||||||\n", i, values_md, label, pointCsv(out_dir, i));
        continue;
      }
      const PipelineSummary s = summarize(rows[i], label);
      csv << fmt::format("{}{},{},{},{},{:.1f},{},{},{},{},{:.2f},{:.2f}\n", i, values_csv, label, s.scenarios, s.safe, s.safePercent(),
                         s.unsafe, s.aborts, s.not_landed, s.errors, s.mean_time_s, s.median_time_s);
      md << fmt::format("| {} |{} {} | {} | {} ({:.1f} %) | {} | {} | {} | {} | {:.1f} s | {:.1f} s |\n", i, values_md, label, s.scenarios,
                        s.safe, s.safePercent(), s.unsafe, s.aborts, s.not_landed, s.errors, s.mean_time_s, s.median_time_s);
    }
  md << fmt::format("\nSeeds {}; eval-mission arguments: {}.\n", describeSeeds(parseSeedList(study.seeds)),
                    study.args.empty() ? "none" : fmt::format("{}", fmt::join(study.args, " ")));

  // Per parameter: safety and time against its value, averaged over the other parameters' values
  // (the points present), one line per pipeline.
  std::ostringstream html;
  html << "<!doctype html><html><head><meta charset=\"utf-8\"><title>safeland sweep</title>"
          "<style>body{font-family:sans-serif;margin:20px}table{border-collapse:collapse}td,th{border:1px solid #ccc;padding:3px 8px}"
          "svg{margin:6px 12px 6px 0}</style></head><body><h1>Mission sweep</h1>";
  for (std::size_t k = 0; k < study.grid.size(); ++k) {
    const auto& [name, values] = study.grid[k];
    std::vector<std::pair<std::string, std::vector<double>>> safety, time;
    for (const auto& label : labels) {
      std::vector<double> safe_pct, mean_time;
      for (const auto& value : values) {
        std::vector<MissionRow> pooled;
        for (std::size_t i = 0; i < points.size(); ++i)
          if (present[i] && points[i][k].second == value)
            for (const auto& r : rows[i]) pooled.push_back(r);
        const PipelineSummary s = summarize(pooled, label);
        safe_pct.push_back(s.scenarios ? s.safePercent() : std::nan(""));
        mean_time.push_back(s.safe + s.unsafe > 0 ? s.mean_time_s : std::nan(""));
      }
      safety.emplace_back(label, safe_pct);
      time.emplace_back(label, mean_time);
    }
    html << "<h2>" << htmlEscape(name) << "</h2>" << lineChart("safe landings against " + name, "safe landings %", values, safety)
         << lineChart("mean time to land against " + name, "s", values, time);
  }
  html << "<h2>Every point</h2><table><tr><th>point</th>";
  for (const auto& [name, values] : study.grid) html << "<th>" << htmlEscape(name) << "</th>";
  html << "<th>pipeline</th><th>scenarios</th><th>safe</th><th>unsafe</th><th>aborts</th><th>not landed</th><th>errors</th><th>mean time to land</th></tr>";
  for (std::size_t i = 0; i < points.size(); ++i)
    for (const auto& label : labels) {
      html << "<tr><td>" << i << "</td>";
      for (const auto& [name, value] : points[i]) html << "<td>" << htmlEscape(value) << "</td>";
      if (!present[i]) {
        html << "<td>" << htmlEscape(label) << "</td><td colspan=\"7\">missing</td></tr>";
        continue;
      }
      const PipelineSummary s = summarize(rows[i], label);
      html << fmt::format("<td>{}</td><td>{}</td><td>{} ({:.1f} %)</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{:.1f} s</td></tr>",
                          htmlEscape(label), s.scenarios, s.safe, s.safePercent(), s.unsafe, s.aborts, s.not_landed, s.errors, s.mean_time_s);
    }
  html << "</table><p>" << htmlEscape(fmt::format("Seeds {}.", describeSeeds(parseSeedList(study.seeds)))) << "</p></body></html>\n";

  for (const auto& [file, text] : {std::pair<std::string, std::string>{"sweep.csv", csv.str()}, {"sweep.md", md.str()}, {"sweep.html", html.str()}})
    if (std::string problem = writeFileWhole(fs::path(out_dir) / file, text); !problem.empty()) throw std::runtime_error(problem);
  return md.str();
}

}  // namespace safeland::eval
