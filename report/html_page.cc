#include "report/html_page.h"

#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>

#include "calib/io/svg_plot.h"
#include "report/report_assets.h"

namespace mmcal {
namespace {

// `text` with every `</tag` written `<\/tag` (the same string to
// JavaScript and JSON; CSS reads `<\/style` as text too): an inlined
// script or stylesheet cannot end its element early.
std::string InlineSafe(std::string_view text, const char* tag) {
  const std::string needle = std::string("</") + tag;
  std::string out;
  out.reserve(text.size());
  std::size_t start = 0;
  while (true) {
    const std::size_t at = text.find(needle, start);
    if (at == std::string_view::npos) break;
    out.append(text.substr(start, at - start));
    out += "<\\/";
    out += tag;
    start = at + needle.size();
  }
  out.append(text.substr(start));
  return out;
}

void AppendScript(std::string_view js, std::string* out) {
  *out += "<script>\n";
  *out += InlineSafe(js, "script");
  *out += "\n</script>\n";
}

}  // namespace

// XML's escaping is HTML's: & < > " ' as entities, and the control
// characters XML forbids dropped.
std::string HtmlEscape(const std::string& text) { return SvgEscape(text); }

std::string Base64(const void* data, std::size_t bytes) {
  static constexpr char kAlphabet[] =
      "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  const auto* p = static_cast<const uint8_t*>(data);
  std::string out;
  out.reserve((bytes + 2) / 3 * 4);
  std::size_t i = 0;
  for (; i + 2 < bytes; i += 3) {
    const uint32_t v =
        (uint32_t{p[i]} << 16) | (uint32_t{p[i + 1]} << 8) | uint32_t{p[i + 2]};
    out += kAlphabet[(v >> 18) & 63];
    out += kAlphabet[(v >> 12) & 63];
    out += kAlphabet[(v >> 6) & 63];
    out += kAlphabet[v & 63];
  }
  if (i < bytes) {
    const bool two = i + 1 < bytes;
    const uint32_t v =
        (uint32_t{p[i]} << 16) | (two ? uint32_t{p[i + 1]} << 8 : 0u);
    out += kAlphabet[(v >> 18) & 63];
    out += kAlphabet[(v >> 12) & 63];
    out += two ? kAlphabet[(v >> 6) & 63] : '=';
    out += '=';
  }
  return out;
}

std::string FormatNumber(double value, int significant) {
  if (std::isnan(value)) return "-";
  if (std::isinf(value)) return value > 0 ? "inf" : "-inf";
  const double magnitude = std::abs(value);
  char buffer[64];
  if (value != 0 && (magnitude < 1e-4 || magnitude >= 1e7)) {
    std::snprintf(buffer, sizeof(buffer), "%.*e", significant - 1, value);
  } else {
    // Digits after the point for `significant` significant digits.
    const int exponent =
        value == 0 ? 0 : static_cast<int>(std::floor(std::log10(magnitude)));
    const int decimals = std::max(0, significant - 1 - exponent);
    std::snprintf(buffer, sizeof(buffer), "%.*f", decimals, value);
  }
  return buffer;
}

std::string BadgeHtml(Status status, const std::string& text) {
  const char* cls = status == Status::kOk       ? "ok"
                    : status == Status::kFailed ? "failed"
                                                : "skipped";
  return std::string("<span class=\"badge ") + cls + "\">" +
         HtmlEscape(text.empty() ? cls : text) + "</span>";
}

std::string HeaderWithUnit(const std::string& name, const std::string& unit) {
  std::string out = HtmlEscape(name);
  if (!unit.empty()) {
    out += " <span class=\"unit\">(" + HtmlEscape(unit) + ")</span>";
  }
  return out;
}

std::string HtmlTable::Render() const {
  std::string out = "<table>\n";
  if (!caption.empty())
    out += "<caption>" + HtmlEscape(caption) + "</caption>\n";
  out += "<thead><tr>";
  for (const std::string& h : headers) out += "<th>" + h + "</th>";
  out += "</tr></thead>\n<tbody>\n";
  for (const std::vector<std::string>& row : rows) {
    out += "<tr>";
    for (std::size_t c = 0; c < row.size(); ++c) {
      const bool num = c < numeric.size() && numeric[c];
      out += num ? "<td class=\"num\">" : "<td>";
      out += row[c] + "</td>";
    }
    out += "</tr>\n";
  }
  out += "</tbody>\n</table>\n";
  return out;
}

std::string FigureHtml(const std::string& body, const std::string& caption) {
  return "<figure>\n" + body + "\n<figcaption>" + HtmlEscape(caption) +
         "</figcaption>\n</figure>\n";
}

int CountPlots(const std::string& html) {
  int count = 0;
  const std::string needle = "<svg class=\"plot\"";
  for (std::size_t at = html.find(needle); at != std::string::npos;
       at = html.find(needle, at + needle.size())) {
    ++count;
  }
  return count;
}

std::string AsPlot(const std::string& svg) {
  if (svg.rfind("<svg class=\"plot\"", 0) == 0) return svg;
  if (svg.rfind("<svg", 0) != 0) return svg;
  return "<svg class=\"plot\"" + svg.substr(4);
}

std::string ReportPage::Render() const {
  std::string out =
      "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
      "<meta name=\"viewport\" content=\"width=device-width, "
      "initial-scale=1\">\n<title>" +
      HtmlEscape(title) + "</title>\n<style>\n" +
      InlineSafe(ReportCss(), "style") + "\n</style>\n";
  AppendScript(ReportJs(), &out);
  out += "</head>\n<body>\n<header><h1>" + HtmlEscape(title) +
         "</h1>\n<dl class=\"meta\">\n";
  for (const auto& [term, html] : meta) {
    out += "<dt>" + HtmlEscape(term) + "</dt><dd>" + html + "</dd>\n";
  }
  out += "</dl>\n</header>\n<nav id=\"toc\"></nav>\n";
  for (const ReportSection& s : sections) {
    out += "<section>\n<h2>" + HtmlEscape(s.title) + "</h2>\n" + s.html +
           "</section>\n";
  }
  if (has_cloud_view) {
    AppendScript(ThreeJs(), &out);
    AppendScript(OrbitControlsJs(), &out);
    AppendScript(ViewerJs(), &out);
  }
  out += "</body>\n</html>\n";
  return out;
}

}  // namespace mmcal
