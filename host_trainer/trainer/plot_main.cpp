// rbd-plot: per-step curves of several evaluations on shared axes, e.g. the
// long-horizon comparison of docs/RESULTS.md:
//   rbd-plot --out f.png --title "prism, test" ours=runs/prism-so3/eval-test-h99/per_step.csv
//            LSTM=runs/prism-lstm/eval-test-h99/per_step.csv   (one command line)
#include <CLI/CLI.hpp>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>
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

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "Plot a column of several per_step.csv files (rbd-eval) against the frame index on shared axes.\n"
      "Each curve is LABEL=CSV; the files must cover the same frames."};
  std::string out, title, y_label = "pixel MSE x1e3", column = "pixel_mse_x1e3_mean", band_column;
  std::vector<std::string> curves;
  app.add_option("--out", out, "PNG to write")->required();
  app.add_option("--title", title, "title above the plot");
  app.add_option("--y-label", y_label, "label of the y axis")->capture_default_str();
  app.add_option("--column", column, "CSV column to plot")->capture_default_str();
  app.add_option("--band-column", band_column, "CSV column drawn as a shaded +- band (e.g. pixel_mse_x1e3_std)");
  app.add_option("curves", curves, "LABEL=CSV, one per curve")->required();
  CLI11_PARSE(app, argc, argv);
  try {
    std::vector<int> steps;
    std::vector<rbd::trainer::Curve> series;
    for (const std::string& spec : curves) {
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
    std::printf("wrote %s\n", out.c_str());
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "rbd-plot: %s\n", e.what());
    return 1;
  }
}
