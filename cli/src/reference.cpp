#include "cli/reference.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <functional>
#include <vector>

namespace ds402::cli {

namespace {

std::vector<const CLI::App*> subcommands_of(const CLI::App& app) {
  // Unnamed subcommands are CLI11's option groups, not commands.
  return app.get_subcommands([](const CLI::App* s) { return !s->get_name().empty(); });
}

/// The options a user sees (hidden ones have the group "").
std::vector<const CLI::Option*> visible_options(const CLI::App& app) {
  return app.get_options(
      [](const CLI::Option* o) { return !o->get_group().empty() && !o->get_positional(); });
}

std::vector<const CLI::Option*> positionals(const CLI::App& app) {
  return app.get_options(
      [](const CLI::Option* o) { return !o->get_group().empty() && o->get_positional(); });
}

/// "-n", "--count" for one option.
std::vector<std::string> switches(const CLI::Option& o) {
  std::vector<std::string> s;
  for (const auto& n : o.get_snames())
    s.push_back("-" + n);
  for (const auto& n : o.get_lnames())
    s.push_back("--" + n);
  return s;
}

/// Flags (add_flag: expected(0)) take no value; options take at least one.
bool takes_value(const CLI::Option& o) { return o.get_items_expected_max() != 0; }

/// The words an option takes when they are a fixed set: CLI11 writes such a set
/// into the type name as "{a,b,c}" (CLI::IsMember, or a type_name given so).
std::vector<std::string> value_words(const CLI::Option& o) {
  const std::string type = o.get_type_name();
  const auto open = type.find('{');
  const auto close = type.find('}', open == std::string::npos ? 0 : open);
  std::vector<std::string> words;
  if (open == std::string::npos || close == std::string::npos) return words;
  std::string word;
  for (const char c : type.substr(open + 1, close - open - 1)) {
    if (c == ',') {
      if (!word.empty()) words.push_back(word);
      word.clear();
    } else if (c != ' ') {
      word += c;
    }
  }
  if (!word.empty()) words.push_back(word);
  return words;
}

std::string upper_of(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(),
                 [](unsigned char c) { return static_cast<char>(std::toupper(c)); });
  return s;
}

/// Text for roff: a backslash is \e, a line may not start with . or '.
std::string roff(const std::string& text) {
  std::string out;
  bool line_start = true;
  for (const char c : text) {
    if (line_start && (c == '.' || c == '\''))
      out += "\\&";
    if (c == '\\')
      out += "\\e";
    else if (c == '-')
      out += "\\-";
    else
      out += c;
    line_start = c == '\n';
  }
  return out;
}

void walk(const CLI::App& app, const std::string& path,
          const std::function<void(const CLI::App&, const std::string&)>& visit) {
  visit(app, path);
  for (const auto* s : subcommands_of(app))
    walk(*s, path + "/" + s->get_name(), visit);
}

}  // namespace

std::string bash_completion(const CLI::App& app, std::string_view program) {
  std::string fn = "_" + std::string(program);
  std::replace(fn.begin(), fn.end(), '-', '_');
  std::vector<std::string> global;
  for (const auto* o : visible_options(app)) {
    for (const auto& s : switches(*o))
      global.push_back(s);
  }
  std::vector<std::string> paths;
  std::string cases;
  walk(app, "", [&](const CLI::App& a, const std::string& path) {
    if (!path.empty())
      paths.push_back(path);
    std::vector<std::string> words;
    for (const auto* s : subcommands_of(a))
      words.push_back(s->get_name());
    for (const auto* o : visible_options(a)) {
      for (const auto& s : switches(*o))
        words.push_back(s);
    }
    if (!path.empty()) {
      for (const auto& g : global) {
        if (std::find(words.begin(), words.end(), g) == words.end())
          words.push_back(g);  // -h/--help is every subcommand's own too
      }
    }
    cases += fmt::format("    \"{}\") words=\"{}\" ;;\n", path, fmt::join(words, " "));
  });
  std::vector<std::string> value_list;
  walk(app, "", [&](const CLI::App& a, const std::string&) {
    for (const auto* o : visible_options(a)) {
      if (!takes_value(*o))
        continue;
      for (const auto& s : switches(*o)) {
        if (std::find(value_list.begin(), value_list.end(), s) == value_list.end())
          value_list.push_back(s);
      }
    }
  });
  // An option whose values are a fixed set completes them: the program's own
  // options at any depth, a subcommand's under its path only.
  std::string value_cases;
  walk(app, "", [&](const CLI::App& a, const std::string& path) {
    for (const auto* o : visible_options(a)) {
      const auto words = value_words(*o);
      if (words.empty()) continue;
      for (const auto& s : switches(*o)) {
        const std::string pattern = path.empty() ? fmt::format("*\" {}\"", s) : fmt::format("\"{} {}\"", path, s);
        value_cases += fmt::format("    {}) COMPREPLY=($(compgen -W \"{}\" -- \"$cur\")); return ;;\n", pattern,
                                   fmt::join(words, " "));
      }
    }
  });
  std::string path_cases;
  for (const auto& p : paths)
    path_cases += fmt::format("      \"{}\") path=\"{}\" ;;\n", p, p);
  return fmt::format(
      "# bash completion for {0}, generated from its command-line definition\n"
      "# ({0} --generate-completion); do not edit.\n"
      "{1}() {{\n"
      "  local cur=${{COMP_WORDS[COMP_CWORD]}} prev=${{COMP_WORDS[COMP_CWORD-1]}}\n"
      "  local path=\"\" words=\"\" i\n"
      "  for ((i = 1; i < COMP_CWORD; i++)); do\n"
      "    case \"$path/${{COMP_WORDS[i]}}\" in\n"
      "{2}"
      "    esac\n"
      "  done\n"
      "  case \"$path $prev\" in\n"
      "{5}"
      "  esac\n"
      "  case \" {3} \" in\n"
      "    *\" $prev \"*) COMPREPLY=($(compgen -f -- \"$cur\")); return ;;\n"
      "  esac\n"
      "  case \"$path\" in\n"
      "{4}"
      "  esac\n"
      "  COMPREPLY=($(compgen -W \"$words\" -- \"$cur\"))\n"
      "}}\n"
      "complete -F {1} {0}\n",
      program, fn, path_cases, fmt::join(value_list, " "), cases, value_cases);
}

std::string man_page(const CLI::App& app, std::string_view program, std::string_view version) {
  std::string out;
  const std::string name(program);
  std::string description = app.get_description();
  if (const auto colon = description.find(": "); description.starts_with(name) && colon != std::string::npos)
    description = description.substr(colon + 2);
  out += fmt::format(".TH {} 1 \"\" \"ds402 {}\" \"User Commands\"\n", upper_of(name), version);
  out += ".\\\" Generated from the program's command-line definition (" + name +
         " --generate-man); do not edit.\n";
  out += fmt::format(".SH NAME\n{} \\- {}\n", roff(name), roff(description));
  const auto option_items = [&](const CLI::App& a) {
    std::string s;
    for (const auto* o : positionals(a)) {
      s += fmt::format(".TP\n.I {}\n{}\n", roff(o->get_name(true)), roff(o->get_description()));
    }
    for (const auto* o : visible_options(a)) {
      std::string names;
      for (const auto& sw : switches(*o))
        names += (names.empty() ? "" : ", ") + fmt::format("\\fB{}\\fR", roff(sw));
      if (takes_value(*o))
        names += fmt::format(" \\fI{}\\fR", roff(o->get_type_name()));
      std::string text = o->get_description();
      if (!o->get_envname().empty())
        text += fmt::format(" (environment: {})", o->get_envname());
      s += fmt::format(".TP\n{}\n{}\n", names, roff(text));
    }
    return s;
  };
  const auto synopsis = [&](const CLI::App& a, const std::string& words) {
    std::string s = fmt::format(".B {}\n", roff(words));
    for (const auto* o : positionals(a))
      s += fmt::format("{}\\fI{}\\fR{}\n", o->get_required() ? "" : "[", roff(upper_of(o->get_name(true))),
                       o->get_required() ? "" : "]");
    if (!visible_options(a).empty())
      s += "[\\fIOPTIONS\\fR]\n";
    if (!subcommands_of(a).empty())
      s += "\\fICOMMAND\\fR ...\n";
    return s;
  };
  out += ".SH SYNOPSIS\n" + synopsis(app, name);
  out += ".SH DESCRIPTION\n" + roff(description) + "\n";
  out += ".PP\nGlobal options may be given before or after the command.\n";
  out += ".SH OPTIONS\n" + option_items(app);
  std::string commands;
  walk(app, "", [&](const CLI::App& a, const std::string& path) {
    if (path.empty())
      return;
    std::string words = name;
    for (std::size_t i = 1, j = 0; i <= path.size(); ++i) {
      if (i == path.size() || path[i] == '/') {
        words += " " + path.substr(j + 1, i - j - 1);
        j = i;
      }
    }
    commands += fmt::format(".SS \"{}\"\n", roff(words));
    commands += synopsis(a, words);
    commands += ".PP\n" + roff(a.get_description()) + "\n";
    commands += option_items(a);
    if (!a.get_footer().empty())
      commands += ".PP\n.nf\n" + roff(a.get_footer()) + "\n.fi\n";
  });
  if (!commands.empty())
    out += ".SH COMMANDS\n" + commands;
  if (!app.get_footer().empty())
    out += ".SH NOTES\n.nf\n" + roff(app.get_footer()) + "\n.fi\n";
  return out;
}

}  // namespace ds402::cli
