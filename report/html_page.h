// The building blocks of mmcal's HTML report (report/run_report.h): text
// escaping, base64, numbers for people, tables with units, figures and
// status badges, and the page that holds the sections and inlines the
// assets (report/assets/README.md gives the structure the assets expect).
// Everything here writes strings; nothing reads a file.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

namespace mmcal {

// `text` with & < > " ' written as entities (and the control characters
// XML forbids dropped): safe in element content and in attribute values.
std::string HtmlEscape(const std::string& text);

// Standard base64 (RFC 4648, with padding) of `bytes` bytes at `data`.
std::string Base64(const void* data, std::size_t bytes);

// A number for a table cell: `significant` significant digits, no
// exponent between 1e-4 and 1e7; "-" for NaN, "inf" / "-inf".
std::string FormatNumber(double value, int significant = 4);

// A stage's or a check's state, drawn as a coloured badge.
enum class Status { kOk, kFailed, kSkipped };
std::string BadgeHtml(Status status, const std::string& text = "");

// A table header cell's content: `name` with its unit in the header's unit
// style, "name (unit)"; `unit` empty for a unitless column.
std::string HeaderWithUnit(const std::string& name, const std::string& unit);

// A table: header cells and rows of cells, both HTML (escape text with
// HtmlEscape); columns marked numeric are right-aligned.
struct HtmlTable {
  std::vector<std::string> headers;
  std::vector<bool> numeric;  // one per column, or empty: none
  std::vector<std::vector<std::string>> rows;
  std::string caption;  // text, escaped when rendered; empty: none

  std::string Render() const;
};

// A figure: an <svg class="plot"> (or any block HTML) and its caption, a
// sentence that says what a good result looks like.
std::string FigureHtml(const std::string& body, const std::string& caption);

// One section of the page: a heading (text) and its HTML.
struct ReportSection {
  std::string title;
  std::string html;
};

// The whole page. The plots are the svg.plot elements of the sections'
// HTML; a cloud view is a div.cloud-view with its JSON data (CloudViewHtml).
struct ReportPage {
  std::string title;  // text
  // Lines under the title: (term, HTML) pairs.
  std::vector<std::pair<std::string, std::string>> meta;
  std::vector<ReportSection> sections;
  bool has_cloud_view = false;  // inline three.js and the viewer

  // The self-contained document: report.css and report.js in the head,
  // three.js, OrbitControls and viewer.js at the end of the body when
  // has_cloud_view (report/assets/README.md).
  std::string Render() const;
};

// The number of "<svg class=\"plot\"" in `html`: the plots a page holds.
int CountPlots(const std::string& html);

// `svg` (a document of RenderSvgPlot or of report/report_plots.h, starting
// "<svg") tagged class="plot" for the page; unchanged when already tagged.
std::string AsPlot(const std::string& svg);

}  // namespace mmcal
