// rbd-plot: curves of several runs or evaluations on shared axes, in two modes.
//
// per_step.csv mode (default): a column of several per_step.csv files of
// rbd-eval against the frame index, e.g. the long-horizon comparison of
// docs/RESULTS.md:
//   rbd-plot --out f.png --title "prism, test" ours=runs/prism-so3/eval-test-h99/per_step.csv
//            LSTM=runs/prism-lstm/eval-test-h99/per_step.csv   (one command line)
//
// --curves mode: learning curves from the learning_curve.jsonl of rbd-train,
// one metric of several runs, or several metrics of one run:
//   rbd-plot --curves --out att.png --metric att_enc_median_deg a=runs/a/learning_curve.jsonl
//            b=runs/b/learning_curve.jsonl   (one command line)
//   rbd-plot --curves --out J.png --metric J_m0,J_m1 --x windows_seen runs/a/learning_curve.jsonl
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <cstdio>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include "figures.h"

namespace {

// Reads column `name` (and the step column "t") of a per_step.csv of rbd-eval.
void read_column(const std::string& path, const std::string& name, std::vector<int>* steps, std::vector<double>* values) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot open");
  std::string line;
  if (!std::getline(in, line)) throw std::runtime_error(path + ": empty");
  std::vector<std::string> header;
  {
    std::stringstream ss(line);
    std::string cell;
    while (std::getline(ss, cell, ',')) header.push_back(cell);
  }
  int t_col = -1, v_col = -1;
  for (std::size_t i = 0; i < header.size(); ++i) {
    if (header[i] == "t") t_col = static_cast<int>(i);
    if (header[i] == name) v_col = static_cast<int>(i);
  }
  if (t_col < 0 || v_col < 0) throw std::runtime_error(path + ": no column 't' or '" + name + "' in: " + line);
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    std::stringstream ss(line);
    std::string cell;
    std::vector<std::string> cells;
    while (std::getline(ss, cell, ',')) cells.push_back(cell);
    if (cells.size() != header.size()) throw std::runtime_error(path + ": ragged row: " + line);
    steps->push_back(std::stoi(cells[static_cast<std::size_t>(t_col)]));
    values->push_back(std::stod(cells[static_cast<std::size_t>(v_col)]));
  }
  if (steps->empty()) throw std::runtime_error(path + ": no rows");
}

// The per_step.csv mode: LABEL=CSV curves sharing their frames.
void plot_per_step(const std::vector<std::string>& inputs, const std::string& out, const std::string& title,
                  const std::string& y_label, const std::string& column, const std::string& band_column) {
  std::vector<int> steps;
  std::vector<rbd::trainer::Curve> series;
  for (const std::string& spec : inputs) {
    const std::size_t eq = spec.find('=');
    if (eq == std::string::npos || eq == 0 || eq + 1 == spec.size()) {
      throw std::runtime_error("curve '" + spec + "': write LABEL=CSV");
    }
    rbd::trainer::Curve c;
    c.label = spec.substr(0, eq);
    std::vector<int> s;
    read_column(spec.substr(eq + 1), column, &s, &c.mean);
    if (!band_column.empty()) {
      std::vector<int> s2;
      read_column(spec.substr(eq + 1), band_column, &s2, &c.std_dev);
    }
    if (steps.empty()) steps = s;
    if (s != steps) throw std::runtime_error(spec.substr(eq + 1) + ": covers other frames than the first file");
    series.push_back(std::move(c));
  }
  rbd::trainer::write_curves_png(out, steps, series, title, y_label);
}

// The JSON objects of a learning_curve.jsonl, in order, with their line
// numbers. Empty lines are skipped; a line that does not parse is an error,
// except the last one, which a run that was stopped mid-write may have left
// torn: it is ignored with a note on stderr.
struct JsonLine {
  int number = 0;
  nlohmann::ordered_json value;
};

std::vector<JsonLine> read_jsonl(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot open");
  std::vector<std::pair<int, std::string>> texts;
  std::string line;
  for (int number = 1; std::getline(in, line); ++number) {
    if (line.find_first_not_of(" \t\r") != std::string::npos) texts.emplace_back(number, line);
  }
  std::vector<JsonLine> lines;
  for (std::size_t i = 0; i < texts.size(); ++i) {
    const auto& [number, text] = texts[i];
    JsonLine l;
    l.number = number;
    try {
      l.value = nlohmann::ordered_json::parse(text);
    } catch (const nlohmann::json::parse_error& e) {
      if (i + 1 == texts.size()) {
        std::fprintf(stderr, "rbd-plot: %s:%d: ignoring a torn last line\n", path.c_str(), number);
        break;
      }
      throw std::runtime_error(path + ":" + std::to_string(number) + ": not JSON: " + e.what());
    }
    if (!l.value.is_object()) {
      throw std::runtime_error(path + ":" + std::to_string(number) + ": not a JSON object");
    }
    lines.push_back(std::move(l));
  }
  if (lines.empty()) throw std::runtime_error(path + ": no JSON lines");
  return lines;
}

// "a, b, c": the keys of `line` whose values are numbers.
std::string numeric_keys(const nlohmann::ordered_json& line) {
  std::string keys;
  for (const auto& [key, value] : line.items()) {
    if (!value.is_number()) continue;
    keys += (keys.empty() ? "" : ", ") + key;
  }
  return keys.empty() ? "(none)" : keys;
}

// The (x, y) points of `metric` against `x_key` in a learning_curve.jsonl:
// lines where either key is missing or null are skipped, a value that is
// neither is an error, and so is a key that no line has.
rbd::trainer::XYCurve read_curve(const std::string& path, const std::vector<JsonLine>& lines,
                                 const std::string& x_key, const std::string& metric) {
  rbd::trainer::XYCurve c;
  bool x_seen = false, metric_seen = false;
  for (const JsonLine& l : lines) {
    auto number = [&](const std::string& key, bool* seen) -> const nlohmann::ordered_json* {
      const auto it = l.value.find(key);
      if (it == l.value.end() || it->is_null()) return nullptr;
      if (!it->is_number()) {
        throw std::runtime_error(path + ":" + std::to_string(l.number) + ": '" + key + "' is not a number: " +
                                 it->dump());
      }
      *seen = true;
      return &*it;
    };
    const nlohmann::ordered_json* x = number(x_key, &x_seen);
    const nlohmann::ordered_json* y = number(metric, &metric_seen);
    if (x == nullptr || y == nullptr) continue;
    c.x.push_back(x->get<double>());
    c.y.push_back(y->get<double>());
  }
  for (const auto& [key, seen, what] : {std::tuple{x_key, x_seen, "x key"}, std::tuple{metric, metric_seen, "metric"}}) {
    if (!seen) {
      throw std::runtime_error(path + ": " + what + " '" + key + "' is in no line; the numeric keys of line " +
                               std::to_string(lines.front().number) + " are: " + numeric_keys(lines.front().value));
    }
  }
  if (c.x.empty()) {
    throw std::runtime_error(path + ": no line has both '" + x_key + "' and '" + metric + "'");
  }
  return c;
}

std::vector<std::string> split_commas(const std::string& s) {
  std::vector<std::string> parts;
  std::stringstream ss(s);
  std::string part;
  while (std::getline(ss, part, ',')) {
    if (part.empty()) throw std::runtime_error("--metric '" + s + "': an empty metric name");
    parts.push_back(part);
  }
  if (parts.empty()) throw std::runtime_error("--metric: no metric name");
  return parts;
}

// The --curves mode: one metric of several LABEL=JSONL runs, or several
// metrics (--metric a,b,c) of one JSONL, LABEL= optional. An empty x_label
// or y_label stands for the x key or the metric list.
void plot_learning_curves(const std::vector<std::string>& inputs, const std::string& out, const std::string& title,
                         const std::string& metric_list, const std::string& x_key, const std::string& x_label,
                         const std::string& y_label, bool log_y) {
  if (metric_list.empty()) throw std::runtime_error("--curves needs --metric KEY (or KEY1,KEY2,... with one file)");
  const std::vector<std::string> metrics = split_commas(metric_list);
  if (metrics.size() > 1 && inputs.size() != 1) {
    throw std::runtime_error("several metrics (--metric " + metric_list + ") take exactly one JSONL file, not " +
                             std::to_string(inputs.size()));
  }
  std::vector<rbd::trainer::XYCurve> series;
  for (const std::string& spec : inputs) {
    std::string label, path = spec;
    const std::size_t eq = spec.find('=');
    const bool whole_is_file = metrics.size() > 1 && std::ifstream(spec).good();
    if (eq != std::string::npos && !whole_is_file) {
      label = spec.substr(0, eq);
      path = spec.substr(eq + 1);
    }
    if (path.empty() || (metrics.size() == 1 && label.empty())) {
      throw std::runtime_error("curve '" + spec + "': write LABEL=JSONL");
    }
    const std::vector<JsonLine> lines = read_jsonl(path);
    for (const std::string& metric : metrics) {
      rbd::trainer::XYCurve c = read_curve(path, lines, x_key, metric);
      c.label = metrics.size() > 1 ? metric : label;
      series.push_back(std::move(c));
    }
  }
  rbd::trainer::write_xy_curves_png(out, series, title, x_label.empty() ? x_key : x_label,
                                    y_label.empty() ? metric_list : y_label, log_y);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "Plot curves of several evaluations or training runs on shared axes, in one of two modes.\n"
      "\n"
      "per_step.csv mode (default): a column of several per_step.csv files (rbd-eval) against the\n"
      "frame index. Each input is LABEL=CSV; the files must cover the same frames.\n"
      "  rbd-plot --out f.png ours=runs/a/eval-test-h99/per_step.csv LSTM=runs/b/eval-test-h99/per_step.csv\n"
      "\n"
      "--curves mode: learning curves from learning_curve.jsonl files (rbd-train, one JSON object a\n"
      "line). The y values are the numeric key --metric of each line, the x values the key --x\n"
      "(default minutes); lines where either is missing or null are left out. Each input is\n"
      "LABEL=JSONL, one curve per run; or, with several metrics --metric a,b,c, a single JSONL\n"
      "(LABEL= optional) and one curve per metric. Empty lines are skipped; a line that is not\n"
      "JSON is an error, except a torn last line of a run that is still writing, which is ignored.\n"
      "  rbd-plot --curves --out att.png --metric att_enc_median_deg a=runs/a/learning_curve.jsonl\n"
      "           b=runs/b/learning_curve.jsonl\n"
      "  rbd-plot --curves --out J.png --metric J_m0,J_m1 --x windows_seen runs/a/learning_curve.jsonl\n"
      "\n"
      "Exit status 1 on any error; prints \"wrote PATH\" on success."};
  std::string out, title, y_label, column = "pixel_mse_x1e3_mean", band_column;
  std::string metric, x_key = "minutes", x_label;
  bool curves_mode = false, log_y = false;
  std::vector<std::string> inputs;
  app.add_option("--out", out, "PNG to write")->required();
  app.add_option("--title", title, "title above the plot");
  app.add_option("--y-label", y_label,
                 "label of the y axis (default: 'pixel MSE x1e3'; with --curves: the --metric value)");
  auto* curves_flag = app.add_flag("--curves", curves_mode, "learning-curve mode: inputs are learning_curve.jsonl files");
  app.add_option("--column", column, "per_step.csv mode: CSV column to plot")
      ->capture_default_str()
      ->excludes(curves_flag);
  app.add_option("--band-column", band_column,
                 "per_step.csv mode: CSV column drawn as a shaded +- band (e.g. pixel_mse_x1e3_std)")
      ->excludes(curves_flag);
  app.add_option("--metric", metric,
                 "--curves: the key plotted on y (required), e.g. att_enc_median_deg; or KEY1,KEY2,... with "
                 "one file")
      ->needs(curves_flag);
  app.add_option("--x", x_key, "--curves: the key plotted on x, e.g. minutes or windows_seen")
      ->capture_default_str()
      ->needs(curves_flag);
  app.add_option("--x-label", x_label, "--curves: label of the x axis (default: the --x key)")->needs(curves_flag);
  app.add_flag("--log-y", log_y, "--curves: log-scale y axis (positive values only)")->needs(curves_flag);
  app.add_option("inputs", inputs,
                 "LABEL=CSV, one per curve; with --curves LABEL=JSONL, or one JSONL with several metrics")
      ->required();
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? 0 : 1;
  }
  try {
    if (curves_mode) {
      plot_learning_curves(inputs, out, title, metric, x_key, x_label, y_label, log_y);
    } else {
      plot_per_step(inputs, out, title, app.count("--y-label") > 0 ? y_label : "pixel MSE x1e3", column, band_column);
    }
    std::printf("wrote %s\n", out.c_str());
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "rbd-plot: %s\n", e.what());
    return 1;
  }
}
