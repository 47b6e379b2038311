// The generic reader, validator and printers of config field lists (config_fields.hpp).
// yaml-cpp is linked PRIVATE to core: no public header includes it.
#include "cinepilot/core/config_fields.hpp"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <set>
#include <sstream>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <yaml-cpp/eventhandler.h>
#include <yaml-cpp/mark.h>
#include <yaml-cpp/yaml.h>

namespace cinepilot::config {
namespace {

// 15 significant digits: exact for every value a person writes, and idempotent (printing a
// value read back from its own printout gives the same text), while a unit conversion's last
// bit (15 deg -> rad -> deg = 14.999999999999998) does not show. Integers without an exponent.
std::string num(double v) {
  char buf[64];
  if (std::isfinite(v) && v == std::floor(v) && std::abs(v) < 1e15) {
    std::snprintf(buf, sizeof buf, "%.0f", v);
  } else {
    std::snprintf(buf, sizeof buf, "%.15g", v);
  }
  return buf;
}

std::string join(const std::vector<std::string>& items) {
  std::string out;
  for (const auto& s : items) out += (out.empty() ? "" : ", ") + s;
  return out;
}

std::string fullKey(const std::string& path, const std::string& key) {
  if (path.empty()) return key;
  if (key.empty()) return path;
  return path + "." + key;
}

// The value as written, short enough for a one-line message.
std::string written(const YAML::Node& node) {
  std::string s;
  if (!node.IsDefined() || node.IsNull()) {
    s = "null";
  } else if (node.IsScalar()) {
    s = node.Scalar();
  } else {
    YAML::Emitter out;
    out << YAML::Flow << node;
    s = out.c_str();
  }
  for (char& c : s)
    if (c == '\n' || c == '\r') c = ' ';
  if (s.size() > 48) s = s.substr(0, 45) + "...";
  return s;
}

[[noreturn]] void failValue(const std::string& key, const std::string& value,
                            const std::string& rule) {
  throw std::invalid_argument(key + " = " + value + ": must be " + rule);
}

// A finite number from a scalar (yaml-cpp reads .inf / .nan as numbers; both are refused).
double scalarNumber(const YAML::Node& node, const std::string& key, const FieldInfo& f) {
  if (!node.IsScalar()) failValue(key, written(node), f.rule());
  double v = 0;
  try {
    v = node.as<double>();
  } catch (const YAML::Exception&) {
    failValue(key, written(node), f.rule());
  }
  return v;
}

bool isIntegral(double v) { return std::isfinite(v) && v == std::floor(v); }

const Range& elementRange(const FieldInfo& f, std::size_t i) {
  return i < f.element_ranges.size() ? f.element_ranges[i] : f.range;
}

std::string inText(const Range& r) {
  const std::string t = r.text();
  if (t == "any finite number") return "";
  return " " + ((t[0] == '[' || t[0] == '(') ? "in " + t : t);
}

// What is wrong with a value: the rule it breaks and, for one bad list element, its index
// (the message then names `key[i]` and that element's own rule).
struct Problem {
  std::string rule;
  long element = -1;
};

std::optional<Problem> checkShape(const FieldInfo& f, const Value& v);

// Checks a value against a field's kind, range, size and choices, then its own rule.
std::optional<Problem> checkValue(const FieldInfo& f, const Value& v) {
  if (auto p = checkShape(f, v)) return p;
  if (f.check) {
    if (auto rule = f.check(v)) return Problem{*rule};
  }
  return std::nullopt;
}

std::optional<Problem> checkShape(const FieldInfo& f, const Value& v) {
  switch (f.kind) {
    case Kind::kReal:
    case Kind::kInt: {
      const double x = std::get<double>(v);
      if (!f.range.contains(x) || (f.kind == Kind::kInt && !isIntegral(x)))
        return Problem{f.rule()};
      return std::nullopt;
    }
    case Kind::kBool:
      return std::nullopt;
    case Kind::kString:
      if (f.non_empty && std::get<std::string>(v).empty()) return Problem{f.rule()};
      return std::nullopt;
    case Kind::kChoice: {
      const std::string& s = std::get<std::string>(v);
      for (const auto& c : f.choices)
        if (c == s) return std::nullopt;
      return Problem{f.rule()};
    }
    case Kind::kRealList:
    case Kind::kIntList: {
      const auto& xs = std::get<std::vector<double>>(v);
      if (f.size != 0 ? xs.size() != f.size
                      : (xs.size() < f.min_size || (f.max_size && xs.size() > f.max_size)))
        return Problem{f.rule()};
      for (std::size_t i = 0; i < xs.size(); ++i) {
        const bool integer = f.kind == Kind::kIntList;
        if (!elementRange(f, i).contains(xs[i]) || (integer && !isIntegral(xs[i])))
          return Problem{
              std::string(integer ? "an integer" : "a finite number") + inText(elementRange(f, i)),
              long(i)};
      }
      return std::nullopt;
    }
    case Kind::kStringList: {
      const auto& xs = std::get<std::vector<std::string>>(v);
      if (xs.size() < f.min_size || (f.max_size && xs.size() > f.max_size))
        return Problem{f.rule()};
      if (f.choices.empty()) return std::nullopt;
      for (std::size_t i = 0; i < xs.size(); ++i) {
        bool found = false;
        for (const auto& c : f.choices) found = found || c == xs[i];
        if (!found) return Problem{"one of " + join(f.choices), long(i)};
      }
      return std::nullopt;
    }
    case Kind::kSection:
    case Kind::kExternal:
      return std::nullopt;
  }
  return std::nullopt;
}

// Converts a YAML node to the field's Value, refusing wrong shapes with the key and rule.
Value parseValue(const FieldInfo& f, const YAML::Node& node, const std::string& key) {
  switch (f.kind) {
    case Kind::kReal:
    case Kind::kInt:
      return scalarNumber(node, key, f);
    case Kind::kBool:
      if (node.IsScalar()) {
        try {
          return node.as<bool>();
        } catch (const YAML::Exception&) {
        }
      }
      failValue(key, written(node), f.rule());
    case Kind::kString:
    case Kind::kChoice:
      if (!node.IsScalar()) failValue(key, written(node), f.rule());
      return node.Scalar();
    case Kind::kRealList:
    case Kind::kIntList: {
      if (!node.IsSequence()) failValue(key, written(node), f.rule());
      std::vector<double> xs;
      for (std::size_t i = 0; i < node.size(); ++i) {
        const YAML::Node item = node[i];
        const std::string rule =
            std::string(f.kind == Kind::kIntList ? "an integer" : "a finite number") +
            inText(elementRange(f, i));
        if (!item.IsScalar()) failValue(key + "[" + std::to_string(i) + "]", written(item), rule);
        try {
          xs.push_back(item.as<double>());
        } catch (const YAML::Exception&) {
          failValue(key + "[" + std::to_string(i) + "]", written(item), rule);
        }
      }
      return xs;
    }
    case Kind::kStringList: {
      if (!node.IsSequence()) failValue(key, written(node), f.rule());
      std::vector<std::string> xs;
      for (std::size_t i = 0; i < node.size(); ++i) {
        if (!node[i].IsScalar()) failValue(key, written(node), f.rule());
        xs.push_back(node[i].Scalar());
      }
      return xs;
    }
    case Kind::kSection:
    case Kind::kExternal:
      break;
  }
  return 0.0;
}

// The distinct next key components below `prefix` ("" for the top level).
std::vector<std::string> childKeys(const std::vector<FieldInfo>& fields,
                                   const std::string& prefix) {
  std::vector<std::string> out;
  std::set<std::string> seen;
  for (const FieldInfo& f : fields) {
    if (f.key.compare(0, prefix.size(), prefix) != 0 || f.key.size() <= prefix.size()) continue;
    const std::string rest = f.key.substr(prefix.size());
    const std::string head = rest.substr(0, rest.find('.'));
    if (seen.insert(head).second) out.push_back(head);
  }
  return out;
}

void readMap(const std::vector<FieldInfo>& fields, const YAML::Node& node, const std::string& path,
             const std::string& prefix, void* object) {
  const std::string here = fullKey(path, prefix.empty() ? "" : prefix.substr(0, prefix.size() - 1));
  if (!node.IsMap())
    failValue(here, written(node), "a map (of " + join(childKeys(fields, prefix)) + ")");
  std::set<std::string> seen;
  for (const auto& kv : node) {
    if (!kv.first.IsScalar()) failValue(here, written(kv.first), "a map with plain key names");
    const std::string name = kv.first.Scalar();
    const std::string rel = prefix + name;
    const std::string key = fullKey(path, rel);
    if (!seen.insert(name).second) throw std::invalid_argument(key + ": given twice");
    const FieldInfo* leaf = nullptr;
    bool has_children = false;
    for (const FieldInfo& f : fields) {
      if (f.key == rel && f.kind != Kind::kSection) leaf = &f;
      if (f.key.size() > rel.size() && f.key.compare(0, rel.size() + 1, rel + ".") == 0)
        has_children = true;
    }
    if (leaf) {
      if (leaf->kind == Kind::kExternal) continue;
      const Value v = parseValue(*leaf, kv.second, key);
      if (const auto p = checkValue(*leaf, v)) {
        if (p->element >= 0)
          failValue(key + "[" + std::to_string(p->element) + "]",
                    written(kv.second[std::size_t(p->element)]), p->rule);
        failValue(key, written(kv.second), p->rule);
      }
      try {
        leaf->set(object, v);
      } catch (const std::invalid_argument& e) {
        failValue(key, written(kv.second), e.what());
      }
    } else if (has_children) {
      if (kv.second.IsNull()) continue;  // `section:` with nothing under it: defaults
      readMap(fields, kv.second, path, rel + ".", object);
    } else {
      throw std::invalid_argument(key + ": unknown key (known: " + join(childKeys(fields, prefix)) +
                                  ")");
    }
  }
}

std::string quoted(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') out += '\\';
    out += c;
  }
  return out + "\"";
}

std::string yamlValue(const FieldInfo& f, const Value& v) {
  if (f.kind == Kind::kString) return quoted(std::get<std::string>(v));
  return formatValue(v);
}

std::string unitText(const FieldInfo& f) { return f.unit.empty() ? "" : "[" + f.unit + "] "; }

}  // namespace

bool Range::contains(double v) const {
  if (!std::isfinite(v)) return false;
  if (lo_open ? !(v > lo) : !(v >= lo)) return false;
  if (hi_open ? !(v < hi) : !(v <= hi)) return false;
  return true;
}

std::string Range::text() const {
  const double big = std::numeric_limits<double>::max();
  const bool no_lo = lo <= -big, no_hi = hi >= big;
  if (no_lo && no_hi) return "any finite number";
  if (no_lo) return std::string(hi_open ? "< " : "<= ") + num(hi);
  if (no_hi) return std::string(lo_open ? "> " : ">= ") + num(lo);
  return std::string(lo_open ? "(" : "[") + num(lo) + ", " + num(hi) + (hi_open ? ")" : "]");
}

const char* kindName(Kind kind) {
  switch (kind) {
    case Kind::kReal:
      return "number";
    case Kind::kInt:
      return "integer";
    case Kind::kBool:
      return "bool";
    case Kind::kString:
      return "string";
    case Kind::kChoice:
      return "choice";
    case Kind::kRealList:
      return "list of numbers";
    case Kind::kIntList:
      return "list of integers";
    case Kind::kStringList:
      return "list of names";
    case Kind::kSection:
      return "section";
    case Kind::kExternal:
      return "records";
  }
  return "?";
}

std::string FieldInfo::rule() const {
  if (!check_doc.empty()) return check_doc;
  const auto in = [](const Range& r) {
    const std::string t = r.text();
    return t == "any finite number" ? std::string()
                                    : " " + (t[0] == '[' || t[0] == '(' ? "in " + t : t);
  };
  const auto sizeText = [&] {
    if (size) return std::to_string(size);
    if (max_size) return std::to_string(min_size) + " to " + std::to_string(max_size);
    return "at least " + std::to_string(min_size);
  };
  const auto elements = [&] {
    if (element_ranges.empty()) return in(range);
    std::vector<std::string> parts;
    for (const Range& r : element_ranges) parts.push_back(r.text());
    return " in " + join(parts) + " respectively";
  };
  switch (kind) {
    case Kind::kReal:
      return "a finite number" + in(range);
    case Kind::kInt:
      return "an integer" + in(range);
    case Kind::kBool:
      return "true or false";
    case Kind::kString:
      return non_empty ? "a non-empty string" : "a string";
    case Kind::kChoice:
      return "one of " + join(choices);
    case Kind::kRealList:
      return "a list of " + sizeText() + " finite numbers" + elements();
    case Kind::kIntList:
      return "a list of " + sizeText() + " integers" + elements();
    case Kind::kStringList:
      return "a list of " + sizeText() + " names" +
             (choices.empty() ? "" : " from " + join(choices));
    case Kind::kSection:
      return "a map";
    case Kind::kExternal:
      return "a list (see the description)";
  }
  return "?";
}

std::string formatValue(const Value& value) {
  if (const double* d = std::get_if<double>(&value)) return num(*d);
  if (const bool* b = std::get_if<bool>(&value)) return *b ? "true" : "false";
  if (const std::string* s = std::get_if<std::string>(&value)) return *s;
  if (const auto* xs = std::get_if<std::vector<double>>(&value)) {
    std::vector<std::string> parts;
    for (double x : *xs) parts.push_back(num(x));
    return "[" + join(parts) + "]";
  }
  const auto& ss = std::get<std::vector<std::string>>(value);
  return "[" + join(ss) + "]";
}

void readYaml(const std::vector<FieldInfo>& fields, const YAML::Node& section,
              const std::string& path, void* object) {
  if (!section.IsDefined() || section.IsNull()) return;
  try {
    readMap(fields, section, path, "", object);
  } catch (const YAML::Exception& e) {
    // Not expected from the checks above; keep the key path in any case.
    throw std::invalid_argument(path + ": malformed YAML: " + e.what());
  }
}

std::optional<std::string> validate(const std::vector<FieldInfo>& fields, const void* object,
                                    const std::string& path) {
  for (const FieldInfo& f : fields) {
    if (!f.get || !f.alias_of.empty()) continue;
    if (f.present && !f.present(object)) continue;
    const Value v = f.get(object);
    if (const auto p = checkValue(f, v)) {
      std::string key = fullKey(path, f.key), value = formatValue(v);
      if (p->element >= 0) {
        key += "[" + std::to_string(p->element) + "]";
        const std::size_t i = std::size_t(p->element);
        if (const auto* xs = std::get_if<std::vector<double>>(&v)) value = num((*xs)[i]);
        if (const auto* ss = std::get_if<std::vector<std::string>>(&v)) value = (*ss)[i];
      }
      return key + " = " + value + ": must be " + p->rule;
    }
  }
  return std::nullopt;
}

std::string printYaml(const std::vector<FieldInfo>& fields, const void* object,
                      const std::string& path) {
  std::ostringstream os;
  std::vector<std::string> open;  // the sections currently open (path components)
  if (!path.empty()) {
    os << path << ":\n";
  }
  const std::size_t base = path.empty() ? 0 : 1;
  for (const FieldInfo& f : fields) {
    if (!f.alias_of.empty()) continue;  // printed once, under its primary key
    std::vector<std::string> parts;
    std::stringstream ks(f.key);
    for (std::string p; std::getline(ks, p, '.');) parts.push_back(p);
    const std::vector<std::string> dirs(parts.begin(), parts.end() - 1);
    std::size_t common = 0;
    while (common < open.size() && common < dirs.size() && open[common] == dirs[common]) ++common;
    open.resize(common);
    for (std::size_t i = common; i < dirs.size(); ++i) {
      os << std::string(2 * (base + i), ' ') << dirs[i] << ":\n";
      open.push_back(dirs[i]);
    }
    const std::string indent(2 * (base + dirs.size()), ' ');
    if (f.kind == Kind::kSection) {
      os << indent << parts.back() << ":  # " << f.doc << "\n";
      open.push_back(parts.back());
    } else if (f.kind == Kind::kExternal) {
      os << indent << "# " << parts.back() << ": " << f.doc << "\n";
    } else if (f.present && !f.present(object)) {
      os << indent << "# " << parts.back() << ": " << f.unset_text << "  # " << unitText(f)
         << f.rule() << "\n";
    } else {
      os << indent << parts.back() << ": " << yamlValue(f, f.get(object)) << "  # " << unitText(f)
         << f.rule() << "\n";
    }
  }
  return os.str();
}

std::string printMarkdown(const std::vector<FieldInfo>& fields, const void* object,
                          const std::string& path) {
  std::ostringstream os;
  os << "| key | default | unit | range | meaning |\n|---|---|---|---|---|\n";
  const auto cell = [](std::string s) {
    std::string out;
    for (char c : s) out += c == '|' ? std::string("\\|") : std::string(1, c);
    return out;
  };
  for (const FieldInfo& f : fields) {
    if (f.kind == Kind::kSection) continue;
    // Built with append: "`" + str + "`" trips a GCC 12 -Wrestrict false positive.
    std::string key(1, '`');
    key.append(fullKey(path, f.key)).push_back('`');
    if (f.kind == Kind::kExternal) {
      os << "| " << key << " | - | | list | " << cell(f.doc) << " |\n";
      continue;
    }
    std::string value = formatValue(f.get(object));
    if (f.kind == Kind::kString) value = value.empty() ? "\"\"" : value;
    if (f.present && !f.present(object)) value = f.unset_text;
    const std::string doc =
        f.alias_of.empty() ? f.doc
                           : f.doc + " (another spelling of `" + fullKey(path, f.alias_of) + "`)";
    const bool plain = f.present && !f.present(object);
    os << "| " << key << " | " << (plain ? "" : "`") << cell(value) << (plain ? "" : "`") << " | "
       << f.unit << " | " << cell(f.rule()) << " | " << cell(doc) << " |\n";
  }
  return os.str();
}

namespace {

// A command-line value as it may appear in a one-line message: control characters as '?',
// at most 48 characters.
std::string shownText(const std::string& text) {
  std::string s = text;
  for (char& c : s)
    if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) c = '?';
  if (s.size() > 48) s = s.substr(0, 45) + "...";
  return s.empty() ? "\"\"" : s;
}

// A decimal number that is the whole text, finite and representable: strtod alone would also
// take hex (0x10), "nan", "inf", leading blanks, and round 1e-400 to 0 or 1e999 to inf.
std::optional<double> strictNumber(const std::string& text) {
  if (text.empty() || text.size() > 64) return std::nullopt;
  for (char c : text)
    if (!((c >= '0' && c <= '9') || c == '.' || c == '-' || c == '+' || c == 'e' || c == 'E'))
      return std::nullopt;
  errno = 0;
  char* end = nullptr;
  const double v = std::strtod(text.c_str(), &end);
  if (end != text.c_str() + text.size() || errno == ERANGE || !std::isfinite(v))
    return std::nullopt;
  return v;
}

}  // namespace

void setFromText(const FieldInfo& f, const std::string& text, void* object) {
  const auto fail = [&](const std::string& rule) { failValue(f.key, shownText(text), rule); };
  Value v;
  switch (f.kind) {
    case Kind::kReal:
    case Kind::kInt: {
      const auto x = strictNumber(text);
      if (!x) fail(f.rule());
      v = *x;
      break;
    }
    case Kind::kBool:
      if (text != "true" && text != "false") fail(f.rule());
      v = text == "true";
      break;
    case Kind::kString:
    case Kind::kChoice:
      v = text;
      break;
    case Kind::kRealList:
    case Kind::kIntList: {
      std::vector<double> xs;
      std::stringstream ss(text);
      for (std::string item; std::getline(ss, item, ',');) {
        const auto x = strictNumber(item);
        if (!x) fail(f.rule());
        xs.push_back(*x);
      }
      v = xs;
      break;
    }
    case Kind::kStringList: {
      std::vector<std::string> xs =
          f.get ? std::get<std::vector<std::string>>(f.get(object)) : std::vector<std::string>{};
      xs.push_back(text);
      v = xs;
      break;
    }
    case Kind::kSection:
    case Kind::kExternal:
      fail("a value of a settable key");
  }
  if (const auto p = checkValue(f, v)) fail(p->rule);
  try {
    f.set(object, v);
  } catch (const std::invalid_argument& e) {
    fail(e.what());
  }
}

const FieldInfo* findField(const std::vector<FieldInfo>& fields, const std::string& key) {
  for (const FieldInfo& f : fields)
    if (f.key == key) return &f;
  return nullptr;
}

std::string readTextFile(const std::string& path, const std::string& what, std::size_t max_bytes) {
  const auto fail = [&](const std::string& reason) {
    throw std::invalid_argument(path + ": cannot open the " + what + ": " + reason);
  };
  const auto failRead = [&](const std::string& reason) {
    throw std::invalid_argument(path + ": cannot read the " + what + ": " + reason);
  };
  if (path.empty()) throw std::invalid_argument("the " + what + " path is empty");
  // stat before open: opening a FIFO for reading would wait for a writer.
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) fail(std::strerror(errno));
  if (S_ISDIR(st.st_mode)) fail("it is a directory");
  if (!S_ISREG(st.st_mode)) fail("not a regular file (a device, pipe or socket)");
  if (static_cast<std::uint64_t>(st.st_size) > max_bytes)
    fail("larger than " + std::to_string(max_bytes >> 20) + " MiB");
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK);
  if (fd < 0) fail(std::strerror(errno));
  std::string text;
  char buf[65536];
  for (;;) {
    const ssize_t n = ::read(fd, buf, sizeof buf);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      const int err = errno;
      ::close(fd);
      failRead(std::strerror(err));
    }
    if (n == 0) break;
    text.append(buf, static_cast<std::size_t>(n));
    if (text.size() > max_bytes) {  // a file that grows, or /proc's size 0
      ::close(fd);
      fail("larger than " + std::to_string(max_bytes >> 20) + " MiB");
    }
  }
  ::close(fd);
  if (text.find('\0') != std::string::npos)
    failRead("binary data (NUL bytes), not a YAML text file");
  return text;
}

namespace {

// Counts the parse events of one document and stops the parser (by throwing from inside it)
// once there are more nodes than the bound. Records where the document starts.
class BoundedEventCounter : public YAML::EventHandler {
 public:
  explicit BoundedEventCounter(std::size_t max_nodes) : max_nodes_(max_nodes) {}
  YAML::Mark start;

  void OnDocumentStart(const YAML::Mark& mark) override { start = mark; }
  void OnDocumentEnd() override {}
  void OnNull(const YAML::Mark& mark, YAML::anchor_t) override { count(mark); }
  void OnAlias(const YAML::Mark& mark, YAML::anchor_t) override { count(mark); }
  void OnScalar(const YAML::Mark& mark, const std::string&, YAML::anchor_t,
                const std::string&) override {
    count(mark);
  }
  void OnSequenceStart(const YAML::Mark& mark, const std::string&, YAML::anchor_t,
                       YAML::EmitterStyle::value) override {
    count(mark);
  }
  void OnSequenceEnd() override {}
  void OnMapStart(const YAML::Mark& mark, const std::string&, YAML::anchor_t,
                  YAML::EmitterStyle::value) override {
    count(mark);
  }
  void OnMapEnd() override {}

 private:
  void count(const YAML::Mark& mark) {
    if (++nodes_ > max_nodes_)
      throw YAML::ParserException(
          mark, "more than " + std::to_string(max_nodes_) + " YAML nodes in one document");
  }
  std::size_t max_nodes_;
  std::size_t nodes_ = 0;
};

}  // namespace

YAML::Node loadYamlDocument(const std::string& text, std::size_t max_nodes) {
  // First pass, events only: at most two documents are asked for, so LoadAll's endless loop
  // cannot start, and the node bound holds inside each.
  {
    std::istringstream in(text);
    YAML::Parser parser(in);
    BoundedEventCounter first(max_nodes);
    if (!parser.HandleNextDocument(first)) return YAML::Node();  // empty, or comments only
    BoundedEventCounter second(max_nodes);
    if (parser.HandleNextDocument(second)) {
      // A second document begins with `---`. Anything else is a token the parser could not
      // place (it yields a null "document" for it without consuming it, endlessly in LoadAll).
      const auto at = static_cast<std::size_t>(std::max(0, second.start.pos));
      if (text.compare(at, 3, "---") != 0) {
        const std::string token = at < text.size() ? std::string(1, text[at]) : "end of text";
        throw YAML::ParserException(second.start,
                                    "unexpected '" + token + "' that the YAML parser cannot place");
      }
      throw YAML::ParserException(second.start,
                                  "a second YAML document starts here (after ---); the file "
                                  "must hold one");
    }
  }
  // The text is one well-formed document of bounded size: build its nodes.
  return YAML::Load(text);
}

}  // namespace cinepilot::config
