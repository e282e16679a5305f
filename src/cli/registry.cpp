#include "cli/registry.h"

#include <algorithm>
#include <fstream>

#include "core/error.h"
#include "core/strings.h"

namespace sw::cli {

std::vector<Command>& commands() {
  static std::vector<Command> list;
  return list;
}

Register::Register(Command c) {
  for (const auto& existing : commands())
    if (existing.name == c.name) SW_THROW(Error, "subcommand '", c.name, "' registered twice");
  commands().push_back(std::move(c));
}

void ConfigOptions::add_to(CLI::App& app, bool required) {
  auto* opt = app.add_option("--config,-c", paths,
                             "YAML config file (may use _base_ inheritance); repeat to stack overlays, later wins")
                  ->take_all();
  if (required) opt->required();
  app.add_option("--set", overrides, "override a config key: --set model.num_layers=6 (repeatable; lists as [1,2])")
      ->allow_extra_args(false)
      ->take_all();
}

namespace {

/// One CLI11 validator description in the help's notation: "INT in [1 - 8]" -> "in [1, 8]", "NONNEGATIVE" ->
/// ">= 0", "POSITIVE" -> "> 0", "{a,b}" -> "in {a, b}"; anything else unchanged.
std::string readable_constraint(const std::string& c) {
  if (c == "NONNEGATIVE") return ">= 0";
  if (c == "POSITIVE") return "> 0";
  const size_t in = c.find(" in [");
  const size_t dash = c.find(" - ", in == std::string::npos ? 0 : in);
  if (in != std::string::npos && dash != std::string::npos && c.back() == ']')
    return "in [" + c.substr(in + 5, dash - in - 5) + ", " + c.substr(dash + 3);
  if (c.size() > 2 && c.front() == '{' && c.back() == '}')
    return "in {" + join(split(c.substr(1, c.size() - 2), ','), ", ") + "}";
  return c;
}

}  // namespace

CLI::Validator at_least(double lo) {
  const std::string bound = readable_number(lo);
  return CLI::Validator(
      [lo, bound](std::string& in) -> std::string {
        double v = 0;
        if (!CLI::detail::lexical_cast(in, v)) return "'" + in + "' is not a number";
        return v >= lo ? std::string() : "must be >= " + bound + ", got " + in;
      },
      ">= " + bound);
}

CLI::Validator positive() {
  return CLI::Validator(
      [](std::string& in) -> std::string {
        double v = 0;
        if (!CLI::detail::lexical_cast(in, v)) return "'" + in + "' is not a number";
        return v > 0 ? std::string() : "must be > 0, got " + in;
      },
      "> 0");
}

HelpFormatter::HelpFormatter() { column_width(34); }

std::string HelpFormatter::make_option_name(const CLI::Option* opt, bool is_positional) const {
  if (is_positional) return CLI::Formatter::make_option_name(opt, true);
  std::vector<std::string> names;
  for (const auto& s : opt->get_snames()) names.push_back("-" + s);
  for (const auto& l : opt->get_lnames()) names.push_back("--" + l);
  return join(names, ", ");
}

std::string HelpFormatter::make_option_opts(const CLI::Option* opt) const {
  if (!opt->get_option_text().empty()) return " " + opt->get_option_text();
  std::string out;
  if (opt->get_type_size() != 0) {
    // get_type_name() is "TYPE:validator description:..."
    const std::vector<std::string> parts = split(opt->get_type_name(), ':');
    if (!parts.empty() && !parts[0].empty()) out += " " + parts[0];
    for (size_t i = 1; i < parts.size(); ++i)
      if (!parts[i].empty()) out += " " + readable_constraint(parts[i]);
    if (opt->get_expected_max() == CLI::detail::expected_max_vector_size)
      out += " ...";
    else if (opt->get_expected_min() > 1)
      out += " x " + std::to_string(opt->get_expected());
    if (opt->get_required()) out += " REQUIRED";
  }
  return out;
}

std::string HelpFormatter::make_option_desc(const CLI::Option* opt) const {
  std::string desc = opt->get_description();
  if (opt->get_type_size() != 0 && !opt->get_default_str().empty())
    desc += " (default: " + opt->get_default_str() + ")";
  return desc;
}

std::string subcommand_error(const CLI::App& app, const std::vector<std::string>& args) {
  const CLI::App* cur = &app;
  std::vector<const CLI::App*> chain{&app};
  auto path_of = [&chain](const std::string& last) {
    std::vector<std::string> words;
    for (size_t i = 1; i < chain.size(); ++i) words.push_back(chain[i]->get_name());
    if (!last.empty()) words.push_back(last);
    return join(words, " ");
  };
  auto names_of = [](const CLI::App* a) {
    std::vector<std::string> names;
    for (const CLI::App* s : a->get_subcommands([](const CLI::App* x) { return !x->get_name().empty(); }))
      names.push_back(s->get_name());
    std::sort(names.begin(), names.end());
    return names;
  };
  auto find_option = [&chain](const std::string& name) -> const CLI::Option* {
    for (auto it = chain.rbegin(); it != chain.rend(); ++it)
      if (const CLI::Option* o = (*it)->get_option_no_throw(name)) return o;
    return nullptr;
  };
  for (size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (a == "--") return "";  // the rest is positional (launch's command)
    if (a == "-h" || a == "--help" || a == "--help-all" || (chain.size() == 1 && a == "--version")) return "";
    if (a.size() > 1 && a[0] == '-') {
      const size_t eq = a.find('=');
      const CLI::Option* opt = find_option(eq == std::string::npos ? a : a.substr(0, eq));
      if (!opt) return "";  // CLI11 names the unknown option
      if (eq != std::string::npos || opt->get_type_size() == 0) continue;
      // skip the option's values, as CLI11 takes them: at least the minimum, then up to the next option or
      // subcommand name
      const std::vector<std::string> subs = names_of(cur);
      int taken = 0;
      while (i + 1 < args.size() && taken < opt->get_expected_max()) {
        const std::string& v = args[i + 1];
        const bool stops = (v.size() > 1 && v[0] == '-') || std::find(subs.begin(), subs.end(), v) != subs.end();
        if (taken >= opt->get_expected_min() && stops) break;
        ++i;
        ++taken;
      }
      continue;
    }
    const std::vector<std::string> subs = names_of(cur);
    if (subs.empty()) return "";  // a leaf command: CLI11 reports stray words
    if (std::find(subs.begin(), subs.end(), a) != subs.end()) {
      for (const CLI::App* s : cur->get_subcommands([&a](const CLI::App* x) { return x->get_name() == a; })) cur = s;
      chain.push_back(cur);
      continue;
    }
    if (!cur->get_options([](const CLI::Option* o) { return o->get_positional(); }).empty()) return "";
    const std::string hint = closest_match(a, subs);
    std::string msg = "unknown subcommand '" + path_of(a) + "'";
    if (!hint.empty()) msg += "; did you mean '" + path_of(hint) + "'?";
    if (chain.size() == 1)
      msg += " ('" + app.get_name() + " --help' lists them)";
    else
      msg += " (subcommands of '" + path_of("") + "': " + join(subs, ", ") + ")";
    return msg;
  }
  if (cur->get_require_subcommand_min() > 0) {
    const std::vector<std::string> subs = names_of(cur);
    if (chain.size() == 1) return "a subcommand is required ('" + app.get_name() + " --help' lists them)";
    return "'" + path_of("") + "' needs a subcommand: " + join(subs, ", ");
  }
  return "";
}

void write_text_file(const std::string& path, const std::string& text) {
  std::ofstream f(path, std::ios::binary);
  SW_CHECK_DATA(f.good(), "cannot write '", path, "'");
  f << text;
  SW_CHECK_DATA(f.good(), "error writing '", path, "'");
}

}  // namespace sw::cli
