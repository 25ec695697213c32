// Config loader: the bytes are a config file, optionally preceded by one `--set` argument on the
// first line when it starts with "/" (e.g. "/ppo/gamma=0.9\n{...}"). Parsed, overridden,
// resolved against cpo-train's schema and turned into an ExperimentConfig, as cpo-train does.
#include "fuzz_target.hpp"
#include "core/config.hpp"
#include "rl/experiment_config.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return cpo::fuzz::run_one([&] {
    std::string_view text = cpo::fuzz::as_text(data, size);
    const cpo::ConfigSchema& schema = cpo::rl::ppo_experiment_schema();
    std::vector<std::pair<std::string, cpo::json>> overrides;
    if (!text.empty() && text.front() == '/' && text.find('\n') != std::string_view::npos) {
      overrides.push_back(cpo::parse_override(text.substr(0, text.find('\n')), schema));
      text.remove_prefix(text.find('\n') + 1);
    }
    cpo::json document = cpo::parse_json(text, "fuzz.json");
    if (document.is_object()) {  // as load_config (which resolves a non-object root at once)
      for (auto& [pointer, value] : overrides) cpo::apply_override(document, pointer, std::move(value), "fuzz.json", pointer);
    }
    const cpo::json resolved = schema.resolve(document, "fuzz.json");
    const cpo::rl::ExperimentConfig config = cpo::rl::parse_experiment(resolved, "fuzz.json");
    cpo::rl::parse_tune_section(resolved, "fuzz.json");
    (void)config;
  });
}
