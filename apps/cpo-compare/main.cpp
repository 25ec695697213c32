/// cpo-compare: the results table of several methods over seeds, from cpo-eval --json documents
/// (one per run and condition): mean ± sd, 95% CI, return kept under a shift, stability, and
/// Welch t-tests with Cohen's d against a baseline, as Markdown, CSV and JSON.
#include <CLI/CLI.hpp>
#include <iostream>
#include <set>

#include "core/app.hpp"
#include "core/error.hpp"
#include "core/fs.hpp"
#include "core/json.hpp"
#include "eval/comparison.hpp"

int main(int argc, char** argv) {
  CLI::App app{"Compare methods over seeds from cpo-eval --json documents (one per run and condition).\n"
               "Prints a Markdown table (or the JSON document with --json): per condition mean ± sd and 95% CI of\n"
               "return, success, collision rate, CFS, latency p50/p99 and the return kept relative to the reference\n"
               "condition; the stability (sd of each run's return across conditions); Welch t-tests and Cohen's d\n"
               "of every method against the baseline. Runs are paired across conditions by the documents' \"run\".\n"
               "Example:\n"
               "  cpo-compare --method ppo runs/shift/ppo-seed*/eval-*.json --method cpo runs/shift/cpo-seed*/eval-*.json \\\n"
               "              --baseline ppo --paper configs/paper/driving_shift.json --csv table.csv"};
  cpo::CommonOptions common;
  cpo::add_common_options(app, common);
  std::vector<std::vector<std::string>> methods;
  std::string baseline, reference = "train", paper_file, markdown_file, csv_file;
  app.add_option("--method", methods, "a method's name followed by its eval JSON files (repeat per method)")
      ->type_name("NAME FILE...")
      ->expected(2, -1)
      ->multi_option_policy(CLI::MultiOptionPolicy::TakeAll)
      ->required();
  app.add_option("--baseline", baseline, "the method the others are tested against (default: the first)")
      ->type_name("NAME");
  app.add_option("--reference-condition", reference, "the condition return_kept is relative to")
      ->capture_default_str()
      ->type_name("CONDITION");
  app.add_option("--paper", paper_file, "a JSON file of a paper's numbers, printed beside ours and labelled as the paper's")
      ->type_name("FILE");
  app.add_option("--markdown", markdown_file, "also write the Markdown report here")->type_name("FILE");
  app.add_option("--csv", csv_file, "also write the CSV table here")->type_name("FILE");

  return cpo::run_app(argc, argv, app, [&] {
    std::vector<cpo::eval::EvalDocument> documents;
    std::set<std::string> names;
    for (const std::vector<std::string>& group : methods) {
      if (group.size() < 2) throw cpo::InputError("--method", group.empty() ? "" : group[0], "a name and at least one file");
      if (!names.insert(group[0]).second) {
        throw cpo::InputError("--method " + group[0], "",
                              "each method name once (give all of a method's files after one --method)");
      }
      for (std::size_t i = 1; i < group.size(); ++i) documents.push_back(cpo::eval::read_eval_document(group[0], group[i]));
    }
    cpo::json paper = nullptr;
    if (!paper_file.empty()) {
      paper = cpo::read_json_file(paper_file);
      cpo::eval::validate_paper_numbers(paper, paper_file);
    }
    const cpo::eval::Comparison comparison = cpo::eval::compare(documents, {baseline, reference});
    const std::string markdown = cpo::eval::comparison_markdown(comparison, paper);
    if (!markdown_file.empty()) cpo::write_file_atomic(markdown_file, markdown);
    if (!csv_file.empty()) cpo::write_file_atomic(csv_file, cpo::eval::comparison_csv(comparison, paper));
    if (common.json) {
      cpo::print_json(cpo::eval::comparison_to_json(comparison, paper));
    } else {
      std::cout << markdown << std::flush;
    }
  });
}
