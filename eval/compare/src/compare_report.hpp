#pragma once
/// The outputs of `safeland compare`: the summary CSV and a self-contained HTML report whose plots
/// are inline SVG drawn here (no script, style sheet, font or image is fetched from anywhere).
#include <string>
#include <utility>
#include <vector>

#include "compare_metrics.hpp"

namespace safeland::compare {

/// One detector instance in the report.
struct DetectorReport {
  std::string name;    ///< stage instance name in the pipeline
  std::string plugin;  ///< type id
  std::string params;  ///< parameters set in the pipeline / on the command line, "k: v, ..."
  DetectorSummary summary;
  std::vector<double> latencies_ms;                  ///< per frame
  std::vector<std::pair<double, double>> diameters;  ///< (reported, ground truth) in metres
  std::vector<double> recall_per_frame;              ///< NaN where the frame had no region or no truth
};

/// Summary of one detector on one scenario (when several scenarios were run).
struct ScenarioRow {
  std::string scenario;
  std::string detector;
  DetectorSummary summary;
};

struct ReportData {
  std::string title = "safeland detector comparison";
  std::string pipeline_file;
  std::string command_line;
  std::string generated_utc;
  std::string source;  ///< source stage and plugin
  long long frames = 0;
  double min_region_m2 = 3.0;
  std::string stop_reason;
  std::vector<std::string> scenarios;  ///< empty: the pipeline's own source settings
  std::vector<DetectorReport> detectors;
  std::vector<ScenarioRow> per_scenario;
  std::string sample_jpeg_base64;  ///< optional picture of one frame with every detector's zones
  std::string sample_caption;
};

/// Colour of the i-th detector, as CSS hex ("#1f77b4") and as OpenCV BGR.
const char* detectorColourHex(std::size_t index);
void detectorColourBgr(std::size_t index, int& b, int& g, int& r);

/// The report page. Only inline SVG and CSS; a tiny inline script records what the browser laid
/// out (body attribute data-render-check) so that a headless-browser test can check rendering.
std::string renderHtml(const ReportData& data);
/// One row per detector (and per scenario and detector when several scenarios were run).
std::string renderSummaryCsv(const ReportData& data);

std::string base64(const std::vector<unsigned char>& bytes);
std::string htmlEscape(const std::string& text);

}  // namespace safeland::compare
