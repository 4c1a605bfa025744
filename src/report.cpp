// Run reports: the --stats JSON and the HTML quality report, both built from the same numbers.
//
// The HTML is well-formed XML (every element closed, attributes quoted, text escaped), so that it can
// be checked with any XML parser; it uses only inline CSS and inline SVG.
#include "warpcubes/report.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <string>
#include <string_view>
#include <tuple>
#include <vector>

#include "file_util.hpp"

namespace warpcubes {
namespace {

// ---------------------------------------------------------------------------------------------
// Number formatting, shared by the JSON and the HTML

/// As the stats JSON writes a double: 17 significant digits, null for inf and NaN.
std::string json_double(double v) {
    if (!std::isfinite(v)) return "null";
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.17g", v);
    return buf;
}

/// As warp_stats_to_json writes a double.
std::string json_double9(double v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.9g", v);
    return buf;
}

/// A double for people: `digits` significant digits, "inf" for infinity.
std::string show(double v, int digits = 6) {
    if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
    if (std::isnan(v)) return "nan";
    char buf[48];
    std::snprintf(buf, sizeof buf, "%.*g", digits, v);
    return buf;
}

const char* topology_name(Topology t) {
    return t == Topology::mc33 ? "mc33" : "classic";
}

std::string triple(const std::array<double, 3>& v) {
    return "[" + json_double(v[0]) + ", " + json_double(v[1]) + ", " + json_double(v[2]) + "]";
}

// ---------------------------------------------------------------------------------------------
// HTML building blocks

/// Escapes text for element content and attribute values. Invalid UTF-8 and control characters
/// (both invalid in XML) become U+FFFD.
std::string escape(std::string_view s) {
    std::string out;
    out.reserve(s.size());
    const char* replacement = "\xEF\xBF\xBD";
    for (std::size_t i = 0; i < s.size();) {
        const unsigned char c = static_cast<unsigned char>(s[i]);
        if (c < 0x80) {
            switch (c) {
            case '&':
                out += "&amp;";
                break;
            case '<':
                out += "&lt;";
                break;
            case '>':
                out += "&gt;";
                break;
            case '"':
                out += "&quot;";
                break;
            case '\'':
                out += "&#39;";
                break;
            default:
                if (c < 0x20 && c != '\t' && c != '\n')
                    out += replacement;
                else
                    out += static_cast<char>(c);
            }
            ++i;
            continue;
        }
        // A well-formed multi-byte sequence is copied, anything else replaced byte by byte.
        std::size_t n = c >= 0xF0 && c <= 0xF4 ? 4 : c >= 0xE0 ? 3 : c >= 0xC2 && c < 0xE0 ? 2 : 0;
        bool ok = n > 0 && i + n <= s.size();
        std::uint32_t cp = n == 2 ? c & 0x1F : n == 3 ? c & 0x0F : c & 0x07;
        for (std::size_t k = 1; ok && k < n; ++k) {
            const unsigned char d = static_cast<unsigned char>(s[i + k]);
            ok = (d & 0xC0) == 0x80;
            cp = (cp << 6) | (d & 0x3F);
        }
        if (ok) {
            ok = (n == 3 && cp >= 0x800 && (cp < 0xD800 || cp > 0xDFFF) && cp != 0xFFFE && cp != 0xFFFF) ||
                 (n == 4 && cp >= 0x10000 && cp <= 0x10FFFF) || n == 2;
        }
        if (ok) {
            out.append(s.substr(i, n));
            i += n;
        } else {
            out += replacement;
            ++i;
        }
    }
    return out;
}

class Html {
public:
    std::string out;

    void raw(std::string_view s) { out += s; }
    void text(std::string_view s) { out += escape(s); }
    /// <tag class="cls">text</tag>
    void element(const char* tag, std::string_view text_content, const char* cls = nullptr) {
        out += '<';
        out += tag;
        if (cls) {
            out += " class=\"";
            out += cls;
            out += '"';
        }
        out += '>';
        text(text_content);
        out += "</";
        out += tag;
        out += '>';
    }
    /// A table cell holding a number from the stats: shown as `shown`, keyed by its JSON path.
    void number_cell(const std::string& key, const std::string& value, const std::string& shown,
                     const char* cls = "num") {
        out += "<td class=\"" + std::string(cls) + "\" data-key=\"" + escape(key) + "\" data-value=\"" +
               escape(value) + "\">";
        text(shown);
        out += "</td>";
    }
};

std::string u64(std::uint64_t v) {
    return std::to_string(v);
}

/// A value in the quality table: JSON text and the shown text of one QualityReport field.
struct Cell {
    std::string value, shown;
};

Cell count_cell(std::uint64_t v) {
    return {u64(v), u64(v)};
}
Cell real_cell(double v, int digits = 6) {
    return {json_double(v), show(v, digits)};
}

struct QualityColumn {
    std::string title;
    std::string key; // "quality", "quality_before_warp", "quality_world"
    const QualityReport* report;
};

struct QualityRow {
    const char* label;
    const char* key;
    Cell (*cell)(const QualityReport&);
};

const QualityRow quality_rows[] = {
    {"triangles", "triangles", [](const QualityReport& q) { return count_cell(q.triangles); }},
    {"vertices", "vertices", [](const QualityReport& q) { return count_cell(q.vertices); }},
    {"smallest angle (deg)", "min_angle_deg",
     [](const QualityReport& q) { return real_cell(q.min_angle_deg); }},
    {"largest angle (deg)", "max_angle_deg",
     [](const QualityReport& q) { return real_cell(q.max_angle_deg); }},
    {"mean smallest angle (deg)", "mean_min_angle_deg",
     [](const QualityReport& q) { return real_cell(q.mean_min_angle_deg); }},
    {"max B", "b_max", [](const QualityReport& q) { return real_cell(q.B_max, 9); }},
    {"mean B", "b_mean", [](const QualityReport& q) { return real_cell(q.B_mean); }},
    {"median B", "b_p50", [](const QualityReport& q) { return real_cell(q.B_p50); }},
    {"B, 99th percentile", "b_p99", [](const QualityReport& q) { return real_cell(q.B_p99); }},
    {"B, 99.9th percentile", "b_p999", [](const QualityReport& q) { return real_cell(q.B_p999); }},
    {"triangles over the bound (B > 1.5)", "b_over_1_5",
     [](const QualityReport& q) { return count_cell(q.B_over_1_5); }},
    {"smallest angle < 10 deg", "min_angle_below_10",
     [](const QualityReport& q) { return count_cell(q.min_angle_below_10); }},
    {"smallest angle < 30 deg", "min_angle_below_30",
     [](const QualityReport& q) { return count_cell(q.min_angle_below_30); }},
    {"zero-area triangles", "zero_area", [](const QualityReport& q) { return count_cell(q.zero_area); }},
    {"shortest edge", "shortest_edge", [](const QualityReport& q) { return real_cell(q.shortest_edge); }},
    {"longest edge", "longest_edge", [](const QualityReport& q) { return real_cell(q.longest_edge); }},
    {"smallest altitude", "min_altitude", [](const QualityReport& q) { return real_cell(q.min_altitude); }},
    {"boundary edges", "boundary_edges", [](const QualityReport& q) { return count_cell(q.boundary_edges); }},
    {"non-manifold edges", "non_manifold_edges",
     [](const QualityReport& q) { return count_cell(q.non_manifold_edges); }},
    {"components", "components", [](const QualityReport& q) { return count_cell(q.components); }},
    {"Euler characteristic", "euler_characteristic",
     [](const QualityReport& q) {
         const std::string s = std::to_string(q.euler_characteristic);
         return Cell{s, s};
     }},
    {"genus", "genus",
     [](const QualityReport& q) {
         const std::string s = std::to_string(q.genus);
         return Cell{s, q.genus < 0 ? std::string("n/a") : s};
     }},
};

void quality_table(Html& h, const std::vector<QualityColumn>& columns) {
    h.raw("<table class=\"grid\"><thead><tr><th>measure</th>");
    for (const QualityColumn& c : columns) h.element("th", c.title, "num");
    h.raw("</tr></thead><tbody>");
    for (const QualityRow& row : quality_rows) {
        const bool bound_row =
            std::string_view(row.key) == "b_max" || std::string_view(row.key) == "b_over_1_5";
        h.raw(bound_row ? "<tr class=\"key\">" : "<tr>");
        h.element("td", row.label);
        for (const QualityColumn& c : columns) {
            const Cell cell = row.cell(*c.report);
            h.number_cell(c.key + "." + row.key, cell.value, cell.shown);
        }
        h.raw("</tr>");
    }
    h.raw("</tbody></table>");
}

/// A round number >= v of the form {1, 2, 5} * 10^k (1 for v <= 0).
double nice_ceiling(double v) {
    if (!(v > 0)) return 1.0;
    const double p = std::pow(10.0, std::floor(std::log10(v)));
    for (double m : {1.0, 2.0, 5.0, 10.0}) {
        if (m * p >= v) return m * p;
    }
    return 10.0 * p;
}

std::string compact_count(double v) {
    char buf[32];
    if (v >= 1e6)
        std::snprintf(buf, sizeof buf, "%gM", v / 1e6);
    else if (v >= 1e3)
        std::snprintf(buf, sizeof buf, "%gk", v / 1e3);
    else
        std::snprintf(buf, sizeof buf, "%g", v);
    return buf;
}

struct Series {
    std::string name;
    const char* color;
    std::vector<std::uint64_t> counts;
};

/// Grouped bar chart of triangle counts per bucket, with axes, tick labels and a legend; bars show
/// their exact count as a tooltip.
void svg_histogram(Html& h, const std::string& title, const std::string& x_label,
                   const std::vector<std::string>& buckets, const std::vector<Series>& series,
                   double shade_from, double shade_to) {
    const double width = 520, height = 300, left = 64, right = 16, top = 52, bottom = 58;
    const double plot_w = width - left - right, plot_h = height - top - bottom;
    double max_count = 0;
    for (const Series& s : series)
        for (std::uint64_t c : s.counts) max_count = std::max(max_count, static_cast<double>(c));
    const double y_max = nice_ceiling(max_count);
    h.raw("<svg class=\"chart\" width=\"" + show(width) + "\" height=\"" + show(height) +
          "\" viewBox=\"0 0 " + show(width) + " " + show(height) + "\" role=\"img\">");
    h.raw("<title>");
    h.text(title);
    h.raw("</title>");
    h.raw("<text x=\"" + show(left) + "\" y=\"20\" class=\"ctitle\">");
    h.text(title);
    h.raw("</text>");
    // The over-bound range (in bucket units) gets a tinted background.
    const double group_w = plot_w / static_cast<double>(buckets.size());
    if (shade_to > shade_from) {
        const double x0 = left + group_w * shade_from;
        h.raw("<rect x=\"" + show(x0) + "\" y=\"" + show(top) + "\" width=\"" +
              show(group_w * (shade_to - shade_from)) + "\" height=\"" + show(plot_h) + "\" class=\"bad\"/>");
    }
    for (int i = 0; i <= 4; ++i) {
        const double v = y_max * i / 4.0;
        const double y = top + plot_h - plot_h * i / 4.0;
        h.raw("<line x1=\"" + show(left) + "\" x2=\"" + show(left + plot_w) + "\" y1=\"" + show(y) +
              "\" y2=\"" + show(y) + "\" class=\"" + (i == 0 ? "axis" : "gridline") + "\"/>");
        h.raw("<text x=\"" + show(left - 6) + "\" y=\"" + show(y + 4) + "\" class=\"ytick\">" +
              compact_count(v) + "</text>");
    }
    h.raw("<line x1=\"" + show(left) + "\" x2=\"" + show(left) + "\" y1=\"" + show(top) + "\" y2=\"" +
          show(top + plot_h) + "\" class=\"axis\"/>");
    const double bar_w = group_w * 0.8 / static_cast<double>(series.size());
    for (std::size_t b = 0; b < buckets.size(); ++b) {
        const double gx = left + group_w * static_cast<double>(b) + group_w * 0.1;
        for (std::size_t s = 0; s < series.size(); ++s) {
            const double c = static_cast<double>(series[s].counts[b]);
            double bh = plot_h * c / y_max;
            if (c > 0 && bh < 1) bh = 1; // keep non-empty buckets visible
            const double x = gx + bar_w * static_cast<double>(s);
            h.raw("<rect x=\"" + show(x) + "\" y=\"" + show(top + plot_h - bh) + "\" width=\"" + show(bar_w) +
                  "\" height=\"" + show(bh) + "\" fill=\"" + series[s].color + "\"><title>");
            h.text(series[s].name + ", " + buckets[b] + ": " + u64(series[s].counts[b]) + " triangles");
            h.raw("</title></rect>");
        }
        h.raw("<text x=\"" + show(gx + group_w * 0.4) + "\" y=\"" + show(top + plot_h + 16) +
              "\" class=\"xtick\">");
        h.text(buckets[b]);
        h.raw("</text>");
    }
    h.raw("<text x=\"" + show(left + plot_w / 2) + "\" y=\"" + show(height - 12) + "\" class=\"xlabel\">");
    h.text(x_label);
    h.raw("</text>");
    h.raw("<text x=\"14\" y=\"" + show(top + plot_h / 2) + "\" class=\"ylabel\" transform=\"rotate(-90 14 " +
          show(top + plot_h / 2) + ")\">triangles</text>");
    double lx = left;
    for (const Series& s : series) {
        h.raw("<rect x=\"" + show(lx) + "\" y=\"29\" width=\"12\" height=\"12\" fill=\"" + s.color + "\"/>");
        h.raw("<text x=\"" + show(lx + 17) + "\" y=\"39\" class=\"legend\">");
        h.text(s.name);
        h.raw("</text>");
        lx += 150;
    }
    h.raw("</svg>");
}

/// The counts of a histogram as a compact table (bucket per column), keyed by JSON path.
void histogram_table(Html& h, const std::vector<std::string>& buckets,
                     const std::vector<std::pair<std::string, std::string>>& series_keys,
                     const std::vector<Series>& series) {
    h.raw("<table class=\"grid small\"><thead><tr><th>bucket</th>");
    for (const std::string& b : buckets) h.element("th", b, "num");
    h.raw("</tr></thead><tbody>");
    for (std::size_t s = 0; s < series.size(); ++s) {
        h.raw("<tr>");
        h.element("td", series_keys[s].first);
        for (std::size_t b = 0; b < buckets.size(); ++b) {
            const std::string v = u64(series[s].counts[b]);
            h.number_cell(series_keys[s].second + "." + std::to_string(b), v, v);
        }
        h.raw("</tr>");
    }
    h.raw("</tbody></table>");
}

void info_row(Html& h, const char* label, const std::string& value) {
    h.raw("<tr>");
    h.element("th", label);
    h.element("td", value);
    h.raw("</tr>");
}

void info_number_row(Html& h, const char* label, const std::string& key, const std::string& value,
                     const std::string& shown) {
    h.raw("<tr>");
    h.element("th", label);
    h.number_cell(key, value, shown, "value");
    h.raw("</tr>");
}

const char* const style = R"(
body{font-family:"DejaVu Sans","Liberation Sans",Arial,Helvetica,sans-serif;color:#1d232a;background:#f4f6f8;margin:0;padding:24px 32px;font-size:14px;line-height:1.4}
h1{font-size:24px;margin:0 0 4px 0}
h2{font-size:17px;margin:0 0 10px 0;color:#27323d}
.sub{color:#5a6673;margin:0 0 18px 0;word-break:break-all}
section{background:#fff;border:1px solid #dde3e8;border-radius:8px;padding:16px 20px;margin:0 0 18px 0}
.row{display:flex;flex-wrap:wrap;gap:18px;align-items:flex-start}
.badge{display:inline-block;padding:4px 12px;border-radius:14px;font-weight:bold;font-size:14px;margin-left:8px}
.ok{background:#d9f2e0;color:#17643a}
.fail{background:#fbe0de;color:#9b1c13}
table{border-collapse:collapse}
table.grid th,table.grid td{border-bottom:1px solid #e6eaee;padding:4px 12px;text-align:left}
table.grid thead th{background:#eef2f5;font-weight:600}
table.info th{text-align:left;padding:3px 16px 3px 0;color:#5a6673;font-weight:normal;white-space:nowrap}
table.info td{padding:3px 0;word-break:break-all}
table.grid th.num,table.grid td.num{text-align:right}
td.num{text-align:right;font-variant-numeric:tabular-nums;font-family:"DejaVu Sans Mono","Liberation Mono",monospace;font-size:13px}
.row.halves > *{flex:1 1 0;min-width:0}
tr.key td{font-weight:bold}
table.small th,table.small td{padding:2px 7px;font-size:12px}
table.small{margin-top:8px}
.chart{background:#fff}
.chart .ctitle{font-size:14px;font-weight:bold;fill:#27323d}
.chart .axis{stroke:#4a5561;stroke-width:1}
.chart .gridline{stroke:#e3e8ec;stroke-width:1}
.chart .ytick{font-size:11px;fill:#4a5561;text-anchor:end}
.chart .xtick{font-size:11px;fill:#4a5561;text-anchor:middle}
.chart .xlabel,.chart .ylabel{font-size:12px;fill:#27323d;text-anchor:middle}
.chart .legend{font-size:12px;fill:#27323d}
.chart .bad{fill:#fdf0ef}
.note{color:#5a6673;font-size:12px;margin:6px 0 0 0}
)";

} // namespace

std::string json_string(const std::string& s) {
    std::string out = "\"";
    for (char c : s) {
        if (c == '"' || c == '\\') {
            out += '\\';
            out += c;
        } else if (static_cast<unsigned char>(c) < 0x20) {
            char buf[8];
            std::snprintf(buf, sizeof buf, "\\u%04x", c);
            out += buf;
        } else {
            out += c;
        }
    }
    return out + "\"";
}

RunInfo run_info(const std::string& input, const Volume& volume) {
    RunInfo info;
    info.input = input;
    info.description = volume.description;
    info.dims = volume.dims();
    info.sample_type = scalar_name(volume.type());
    info.spacing = volume.spacing;
    info.origin = volume.origin;
    info.axes = volume.axes;
    info.space = info.file_space = volume.space;
    return info;
}

std::string run_stats_json(const RunInfo& info, const PipelineOptions& options,
                           const PipelineResult& result) {
    std::string j = "{\n";
    j += "  \"input\": " + json_string(info.input) + ",\n";
    j += "  \"description\": " + json_string(info.description) + ",\n";
    j += "  \"dims\": [" + std::to_string(info.dims[0]) + ", " + std::to_string(info.dims[1]) + ", " +
         std::to_string(info.dims[2]) + "],\n";
    j += "  \"spacing\": " + triple(info.spacing) + ",\n";
    j += "  \"origin\": " + triple(info.origin) + ",\n";
    j += "  \"axes\": [" + triple(info.axes[0]) + ", " + triple(info.axes[1]) + ", " + triple(info.axes[2]) +
         "],\n";
    auto space_json = [](AnatomicalSpace space) {
        return space == AnatomicalSpace::none ? std::string("null") : json_string(space_name(space));
    };
    j += "  \"space\": " + space_json(info.space) + ",\n";
    if (info.file_space != info.space) j += "  \"file_space\": " + space_json(info.file_space) + ",\n";
    j += "  \"iso\": " + json_double(options.extract.iso) + ",\n";
    if (!info.labels.empty()) {
        j += "  \"labels\": [";
        for (std::size_t i = 0; i < info.labels.size(); ++i)
            j += (i ? ", " : "") + json_double(info.labels[i]);
        j += "],\n";
    }
    if (info.smooth > 0 && !info.smooth_world) j += "  \"smooth_sigma\": " + json_double(info.smooth) + ",\n";
    if (info.smooth > 0 && info.smooth_world) {
        j += "  \"smooth_sigma_world\": " + json_double(info.smooth) + ",\n";
        j += "  \"smooth_sigma_samples\": " + triple(info.smooth_samples) + ",\n";
    }
    if (info.step > 1) j += "  \"step\": " + std::to_string(info.step) + ",\n";
    if (info.frame) j += "  \"frame\": " + std::to_string(*info.frame) + ",\n";
    j += std::string("  \"topology\": \"") + topology_name(options.extract.topology) + "\",\n";
    j += std::string("  \"close_border\": ") + (options.close_border ? "true" : "false") + ",\n";
    j += std::string("  \"warped\": ") + (result.warped ? "true" : "false") + ",\n";
    if (options.components.active()) {
        const ComponentCounts& c = result.components;
        j += std::string("  \"components\": {\"largest_only\": ") +
             (options.components.largest_only ? "true" : "false") +
             ", \"min_triangles\": " + std::to_string(options.components.min_triangles) +
             ", \"found\": " + std::to_string(c.components) + ", \"kept\": " + std::to_string(c.kept) +
             ", \"largest_triangles\": " + std::to_string(c.largest_triangles) +
             ", \"triangles_removed\": " + std::to_string(c.triangles_removed) +
             ", \"vertices_removed\": " + std::to_string(c.vertices_removed) + "},\n";
    }
    j += "  \"vertices\": " + std::to_string(result.mesh.vertex_count()) + ",\n";
    j += "  \"triangles\": " + std::to_string(result.mesh.triangle_count()) + ",\n";
    j += "  \"timings_s\": {\"read\": " + json_double(info.read_s);
    for (const auto& [stage, s] : result.timings) j += ", \"" + stage + "\": " + json_double(s);
    j += ", \"write\": " + json_double(info.write_s) + ", \"total\": " + json_double(info.total_s) + "},\n";
    if (result.warped) {
        j += "  \"warp\": " + warp_stats_to_json(result.warp, options.warp_options) + ",\n";
        j += "  \"quality_before_warp\": " + quality_to_json(result.quality_before_warp) + ",\n";
    }
    if (result.anisotropic) j += "  \"quality_world\": " + quality_to_json(result.quality_world) + ",\n";
    j += "  \"quality_units\": \"grid\",\n";
    j += "  \"quality\": " + quality_to_json(result.quality) + "\n}\n";
    return j;
}

std::string run_report_html(const RunInfo& info, const PipelineOptions& options,
                            const PipelineResult& result) {
    Html h;
    const QualityReport& q = result.quality;
    const bool met = q.B_max <= 1.5;
    h.raw("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"/>");
    h.raw("<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\"/><title>");
    h.text("warpcubes report: " + info.input);
    h.raw("</title><style>");
    h.raw(style);
    h.raw("</style></head><body>\n");

    // Title
    h.raw("<h1>warpcubes quality report");
    h.raw(met ? "<span class=\"badge ok\">B &lt;= 1.5 met</span>"
              : "<span class=\"badge fail\">B &lt;= 1.5 not met</span>");
    h.raw("</h1><p class=\"sub\">");
    h.text(info.input);
    h.raw("</p>\n");

    // Input and options
    h.raw("<section><h2>Input and options</h2><div class=\"row halves\"><table class=\"info\">");
    info_row(h, "input", info.input);
    info_row(h, "description", info.description);
    h.raw("<tr><th>dimensions</th><td>");
    for (int c = 0; c < 3; ++c) {
        if (c > 0) h.raw(" &#215; ");
        const std::string d = std::to_string(info.dims[c]);
        h.raw("<span data-key=\"dims." + std::to_string(c) + "\" data-value=\"" + d + "\">" + d + "</span>");
    }
    h.raw("</td></tr>");
    info_row(h, "sample type", info.sample_type);
    for (const auto& [label, key, v] :
         {std::tuple{"spacing", "spacing", &info.spacing}, std::tuple{"origin", "origin", &info.origin}}) {
        h.raw("<tr><th>");
        h.raw(label);
        h.raw("</th><td>");
        for (int c = 0; c < 3; ++c) {
            if (c > 0) h.raw(", ");
            h.raw(std::string("<span data-key=\"") + key + "." + std::to_string(c) + "\" data-value=\"" +
                  json_double((*v)[c]) + "\">" + escape(show((*v)[c])) + "</span>");
        }
        h.raw("</td></tr>");
    }
    if (info.axes != identity_axes) {
        // An oblique or permuted grid: where each grid axis points in world space.
        h.raw("<tr><th>axis directions</th><td>");
        for (int a = 0; a < 3; ++a) {
            if (a > 0) h.raw("; ");
            h.raw(std::string(1, char('i' + a)) + " (");
            for (int c = 0; c < 3; ++c) {
                if (c > 0) h.raw(", ");
                h.raw("<span data-key=\"axes." + std::to_string(a) + "." + std::to_string(c) +
                      "\" data-value=\"" + json_double(info.axes[a][c]) + "\">" +
                      escape(show(info.axes[a][c])) + "</span>");
            }
            h.raw(")");
        }
        h.raw("</td></tr>");
    }
    if (info.space != AnatomicalSpace::none) {
        h.raw("<tr><th>anatomical frame</th><td>");
        h.raw(space_name(info.space));
        if (info.file_space != info.space) {
            h.raw(" (converted from the file&#39;s ");
            h.raw(space_name(info.file_space));
            h.raw(")");
        }
        h.raw("</td></tr>");
    }
    h.raw("</table><table class=\"info\">");
    if (!info.labels.empty()) {
        std::string labels;
        for (std::size_t i = 0; i < info.labels.size(); ++i)
            labels += (i ? ", " : "") + show(info.labels[i], 9);
        info_row(h, "labels meshed", labels + " (the boundary of their region: their mask at iso 0.5)");
    }
    if (info.smooth > 0 && !info.smooth_world)
        info_row(h, "smoothed", "Gaussian blur of sigma " + show(info.smooth) + " samples (--smooth)");
    if (info.smooth > 0 && info.smooth_world)
        info_row(h, "smoothed",
                 "Gaussian blur of sigma " + show(info.smooth) +
                     " world units: " + show(info.smooth_samples[0]) + ", " + show(info.smooth_samples[1]) +
                     ", " + show(info.smooth_samples[2]) + " samples along x, y, z (--smooth " +
                     show(info.smooth) + "mm)");
    if (info.frame)
        info_row(h, "volume of the file", std::to_string(*info.frame) + " (--frame; 0 is the first)");
    if (info.step > 1)
        info_row(h, "grid meshed",
                 "one sample in " + std::to_string(info.step) + " along each axis (--step)");
    info_number_row(h, "iso value", "iso", json_double(options.extract.iso), show(options.extract.iso, 9));
    info_row(h, "topology", topology_name(options.extract.topology));
    info_row(h, "at the volume's border",
             options.close_border ? "closed, capped half a sample outside the faces (--close-border)"
                                  : "open");
    info_row(h, "warping", result.warped ? "on" : "off (--no-warp)");
    if (options.components.active()) {
        const ComponentCounts& c = result.components;
        std::string kept =
            options.components.largest_only
                ? "the largest"
                : "those of " + std::to_string(options.components.min_triangles) + " triangles or more";
        if (options.components.largest_only && options.components.min_triangles > 1)
            kept += " if of " + std::to_string(options.components.min_triangles) + " triangles or more";
        info_row(h, "pieces kept",
                 kept + ": " + std::to_string(c.kept) + " of " + std::to_string(c.components) + " (" +
                     std::to_string(c.triangles_removed) + " triangles removed)");
    }
    if (result.warped) {
        info_row(h, "epsilon (shortest edge kept)", show(options.warp_options.epsilon) + " voxel");
        info_row(h, "eta (smallest altitude kept)", show(options.warp_options.eta) + " voxel");
        info_row(h, "repair pass", options.warp_options.repair ? "on" : "off");
    }
    info_row(h, "orientation",
             options.extract.normals_toward_increasing ? "toward increasing values (--flip)"
                                                       : "toward decreasing values");
    info_row(h, "normals", info.normals ? "from the field gradient" : "none");
    info_row(h, "threads", options.extract.threads == 0 ? "all" : std::to_string(options.extract.threads));
    info_row(h, "mesh written", info.output.empty() ? "none" : info.output);
    h.raw("</table></div></section>\n");

    // Quality summary
    h.raw("<section><h2>Quality (grid units)</h2>");
    std::vector<QualityColumn> columns;
    if (result.warped)
        columns.push_back({"Marching Cubes", "quality_before_warp", &result.quality_before_warp});
    columns.push_back({result.warped ? "warped" : "result (not warped)", "quality", &result.quality});
    if (result.anisotropic)
        columns.push_back({"result, world units", "quality_world", &result.quality_world});
    quality_table(h, columns);
    h.raw("<p class=\"note\">B = circumradius / shortest edge; B &lt;= 1.5 means every angle is at least "
          "19.47 degrees. The bound is stated in grid units (index space).</p></section>\n");

    // Histograms
    h.raw("<section><h2>Distributions</h2><div class=\"row\">");
    std::vector<std::string> angle_buckets;
    for (int i = 0; i < 10; ++i)
        angle_buckets.push_back(std::to_string(6 * i) + "-" + std::to_string(6 * i + 6));
    const std::vector<std::string> b_buckets = {"<1", "1-1.5", "1.5-2", "2-5", ">5"};
    std::vector<Series> angle_series, b_series;
    std::vector<std::pair<std::string, std::string>> keys;
    auto add_series = [&](const std::string& name, const char* color, const QualityReport& r,
                          const std::string& key) {
        angle_series.push_back({name, color, {r.min_angle_histogram.begin(), r.min_angle_histogram.end()}});
        b_series.push_back({name, color, {r.B_histogram.begin(), r.B_histogram.end()}});
        keys.emplace_back(name, key);
    };
    if (result.warped)
        add_series("Marching Cubes", "#a9b4bf", result.quality_before_warp, "quality_before_warp");
    add_series(result.warped ? "warped" : "result", "#2f7fc1", result.quality, "quality");
    std::vector<std::pair<std::string, std::string>> angle_keys, b_keys;
    for (const auto& [name, key] : keys) {
        angle_keys.emplace_back(name, key + ".min_angle_histogram");
        b_keys.emplace_back(name, key + ".b_histogram");
    }
    svg_histogram(h, "Smallest angle per triangle",
                  "smallest angle (degrees); shaded: below 19.47 is over the bound", angle_buckets,
                  angle_series, 0.0, 3.0 + (19.4712206 - 18.0) / 6.0);
    svg_histogram(h, "B = circumradius / shortest edge", "B (shaded: over the bound 1.5)", b_buckets,
                  b_series, 2.0, 5.0);
    h.raw("</div><div class=\"row\">");
    histogram_table(h, angle_buckets, angle_keys, angle_series);
    histogram_table(h, b_buckets, b_keys, b_series);
    h.raw("</div></section>\n");

    // Timings
    h.raw("<section><h2>Timings (seconds)</h2><div class=\"row\"><table "
          "class=\"grid\"><thead><tr><th>stage</th>"
          "<th class=\"num\">seconds</th></tr></thead><tbody>");
    struct Stage {
        std::string label, key, value;
        double seconds;
        bool sub;
    };
    std::vector<Stage> stages;
    stages.push_back({"read", "timings_s.read", json_double(info.read_s), info.read_s, false});
    for (const auto& [name, s] : result.timings) {
        const std::string label = name == "extract"               ? "extract (Marching Cubes)"
                                  : name == "quality_before_warp" ? "quality before warping"
                                  : name == "sample_range"        ? "sample range (for the default iso)"
                                                                  : name;
        stages.push_back({label, "timings_s." + name, json_double(s), s, false});
        if (name == "warp" && result.warped) {
            const WarpStats& w = result.warp;
            stages.push_back({"short edges at corners", "warp.timings_s.short_edges",
                              json_double9(w.short_edges_s), w.short_edges_s, true});
            stages.push_back({"short altitudes", "warp.timings_s.altitudes", json_double9(w.altitudes_s),
                              w.altitudes_s, true});
            stages.push_back({"final short edges", "warp.timings_s.final_short_edges",
                              json_double9(w.final_short_edges_s), w.final_short_edges_s, true});
            stages.push_back({"repair", "warp.timings_s.repair", json_double9(w.repair_s), w.repair_s, true});
        }
    }
    stages.push_back({"write", "timings_s.write", json_double(info.write_s), info.write_s, false});
    stages.push_back({"total", "timings_s.total", json_double(info.total_s), info.total_s, false});
    for (const Stage& s : stages) {
        h.raw("<tr>");
        h.element("td", (s.sub ? "\xC2\xA0\xC2\xA0\xC2\xA0\xC2\xA0warp pass: " : "") + s.label);
        h.number_cell(s.key, s.value, show(s.seconds, 4));
        h.raw("</tr>");
    }
    h.raw("</tbody></table>");
    // Horizontal bars relative to the total.
    const double bar_h = 18, chart_w = 520, label_w = 190;
    const double chart_h = bar_h * static_cast<double>(stages.size()) + 10;
    h.raw("<svg class=\"chart\" width=\"" + show(chart_w) + "\" height=\"" + show(chart_h) +
          "\" viewBox=\"0 0 " + show(chart_w) + " " + show(chart_h) +
          "\" role=\"img\"><title>time per stage</title>");
    const double total = std::max(info.total_s, 1e-12);
    for (std::size_t i = 0; i < stages.size(); ++i) {
        const double y = 5 + bar_h * static_cast<double>(i);
        const double w = std::max(0.0, std::min(1.0, stages[i].seconds / total)) * (chart_w - label_w - 70);
        h.raw("<text x=\"" + show(label_w - 6) + "\" y=\"" + show(y + 13) + "\" class=\"ytick\">");
        h.text(stages[i].label);
        h.raw("</text><rect x=\"" + show(label_w) + "\" y=\"" + show(y + 3) + "\" width=\"" +
              show(std::max(w, 0.5)) + "\" height=\"" + show(bar_h - 6) + "\" fill=\"" +
              (stages[i].sub ? "#8fbce6" : "#2f7fc1") + "\"/>");
        h.raw("<text x=\"" + show(label_w + w + 5) + "\" y=\"" + show(y + 13) + "\" class=\"legend\">" +
              escape(show(stages[i].seconds, 3)) + " s</text>");
    }
    h.raw("</svg></div></section>\n");

    // Warp statistics
    if (result.warped) {
        const WarpStats& w = result.warp;
        h.raw(
            "<section><h2>Warp statistics</h2><div class=\"row\"><table class=\"grid\"><thead><tr><th>corner "
            "clusters collapsed</th><th class=\"num\">count</th></tr></thead><tbody>");
        for (int k = 0; k < static_cast<int>(ClusterKind::count); ++k) {
            const char* name = cluster_kind_name(static_cast<ClusterKind>(k));
            h.raw("<tr>");
            h.element("td", name);
            h.number_cell(std::string("warp.clusters.") + name, u64(w.clusters[k]), u64(w.clusters[k]));
            h.raw("</tr>");
        }
        h.raw("</tbody></table><table class=\"grid\"><thead><tr><th>operation</th><th "
              "class=\"num\">count</th></tr>"
              "</thead><tbody>");
        const std::pair<const char*, std::uint64_t> counts[] = {
            {"clusters_refused", w.clusters_refused}, {"vertices_pushed", w.vertices_pushed},
            {"bubbles_dropped", w.bubbles_dropped},   {"altitude_collapses", w.altitude_collapses},
            {"altitude_refused", w.altitude_refused}, {"final_collapses", w.final_collapses},
            {"final_refused", w.final_refused},       {"repair_flips", w.repair_flips},
            {"repair_collapses", w.repair_collapses}, {"repair_moves", w.repair_moves},
            {"repair_removals", w.repair_removals},   {"diagonals_parted", w.diagonals_parted},
        };
        for (const auto& [name, v] : counts) {
            std::string label = name;
            std::replace(label.begin(), label.end(), '_', ' ');
            h.raw("<tr>");
            h.element("td", label);
            h.number_cell(std::string("warp.") + name, u64(v), u64(v));
            h.raw("</tr>");
        }
        h.raw("<tr>");
        h.element("td", "bubbles' Euler characteristic");
        h.number_cell("warp.bubbles_euler", std::to_string(w.bubbles_euler), std::to_string(w.bubbles_euler));
        h.raw("</tr><tr>");
        h.element("td", "largest vertex displacement (voxel)");
        h.number_cell("warp.max_displacement", json_double9(w.max_displacement), show(w.max_displacement));
        struct Row {
            const char *key, *label;
            std::uint64_t value;
        };
        auto add_rows = [&](std::initializer_list<Row> rows) {
            for (const Row& row : rows) {
                h.raw("</tr><tr>");
                h.element("td", row.label);
                h.number_cell(std::string("warp.") + row.key, u64(row.value), u64(row.value));
            }
        };
        if (w.close_sheets_checked)
            add_rows({
                {"close_sheet_places", "places where sheets come close", w.close_sheet_places},
                {"close_sheet_triangles", "triangles checked near them", w.close_sheet_triangles},
                {"close_sheet_pairs", "pairs of those that met (warped again)", w.close_sheet_pairs},
            });
        if (w.intersections_checked)
            add_rows({
                {"crossing_pairs", "pairs of triangles that meet (checked)", w.crossing_pairs},
                {"rounds", "warps run (guarded after the first)", w.rounds},
                {"guard_refusals", "changes refused by the guard in space", w.guard_refusals},
                {"untangled", "crossings set apart by a small move", w.untangled},
            });
        h.raw("</tr></tbody></table></div></section>\n");
    }

    // Triangles over the bound
    h.raw("<section><h2>Triangles over the bound B &gt; 1.5</h2>");
    if (q.B_over_1_5 == 0) {
        h.raw("<p data-key=\"quality.b_over_1_5\" data-value=\"0\">none</p>");
    } else {
        const std::size_t listed = std::min<std::size_t>(result.over_bound.size(), report_over_bound_rows);
        h.raw("<p>");
        h.raw("<span data-key=\"quality.b_over_1_5\" data-value=\"" + u64(q.B_over_1_5) + "\">" +
              u64(q.B_over_1_5) + "</span> triangles");
        if (listed < q.B_over_1_5) h.raw(", the first " + std::to_string(listed) + " by index listed");
        h.raw(" (B in grid units, centroid in world coordinates).</p>");
        if (listed > 0) {
            h.raw("<table class=\"grid\" id=\"over-bound\"><thead><tr><th class=\"num\">triangle</th><th "
                  "class=\"num\">centroid x</th><th class=\"num\">y</th><th class=\"num\">z</th><th "
                  "class=\"num\">B</th></tr></thead><tbody>");
            for (std::size_t i = 0; i < listed; ++i) {
                const OverBoundTriangle& o = result.over_bound[i];
                h.raw("<tr><td class=\"num\">" + u64(o.triangle) + "</td>");
                for (int c = 0; c < 3; ++c)
                    h.raw("<td class=\"num\">" + escape(show(o.centroid[c], 7)) + "</td>");
                h.raw("<td class=\"num\">" + escape(show(o.B, 7)) + "</td></tr>");
            }
            h.raw("</tbody></table>");
        }
    }
    h.raw("</section>\n");
    if (result.warp.intersections_checked) {
        h.raw("<section><h2>Triangles that meet</h2>");
        if (result.warp.checked_for_bound)
            h.raw("<p>Checked although not asked for: the first warp left triangles over the bound, so "
                  "the mesh was checked for triangles that meet (their usual cause) and warped again, "
                  "guarded around any found.</p>");
        if (result.warp.crossing_pairs == 0) {
            h.raw("<p data-key=\"warp.crossing_pairs\" data-value=\"0\">none</p>");
        } else {
            const std::size_t listed =
                std::min<std::size_t>(result.crossing_centres.size(), report_over_bound_rows);
            h.raw("<p>" + u64(result.warp.crossing_pairs) + " pairs");
            if (listed < result.warp.crossing_pairs)
                h.raw(", the first " + std::to_string(listed) + " listed");
            h.raw(" (the centre of each pair's box, world coordinates).</p>");
            h.raw("<table class=\"grid\" id=\"crossings\"><thead><tr><th class=\"num\">x</th><th "
                  "class=\"num\">y</th><th class=\"num\">z</th></tr></thead><tbody>");
            for (std::size_t i = 0; i < listed; ++i) {
                h.raw("<tr>");
                for (int c = 0; c < 3; ++c)
                    h.raw("<td class=\"num\">" + escape(show(result.crossing_centres[i][c], 7)) + "</td>");
                h.raw("</tr>");
            }
            h.raw("</tbody></table>");
        }
        h.raw("</section>\n");
    }
    h.raw("<p class=\"note\">Generated by warpcubes " WARPCUBES_VERSION ".</p>\n</body></html>\n");
    return std::move(h.out);
}

void write_run_report(const std::string& path, const RunInfo& info, const PipelineOptions& options,
                      const PipelineResult& result) {
    const std::string html = run_report_html(info, options, result);
    detail::AtomicFileWriter out(path);
    out.write(html);
    out.commit();
}

} // namespace warpcubes
