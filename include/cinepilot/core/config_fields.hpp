#pragma once
/// @file
/// One field list per config struct: every setting's key, unit, range (or allowed names) and
/// documentation, and how to reach it in the struct. The same list feeds
///   - the YAML reader (`readYaml`): unknown keys are refused with the list of known keys;
///     wrong types, non-integers for integer keys, non-finite numbers and out-of-range values
///     are refused naming the full key path and the range;
///   - the validator (`validate`): the same ranges checked on a struct built in code;
///   - the printers (`printYaml`, `printMarkdown`): the effective values with units and ranges
///     (`cinepilot --print-config`) and the reference table of docs/config.md.
/// Rules that relate two fields (free < occupied threshold, truncation <= 127 voxels) stay
/// explicit checks in each config's own validate(), run after the field checks.
///
/// Every message has the form
///   `<section>.<key> = <value as written>: must be <rule>` (a bad value) or
///   `<section>.<key>: unknown key (known: a, b, ...)`,
/// thrown as std::invalid_argument, so it fits on one line and names the key.
///
/// yaml-cpp stays private: YAML::Node is only forward-declared here.

#include <algorithm>
#include <cstdint>
#include <functional>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <utility>
#include <variant>
#include <vector>

namespace YAML {
class Node;
}

namespace cinepilot::config {

/// A closed or half-open interval of finite numbers, in the units the file uses.
struct Range {
  double lo = -std::numeric_limits<double>::max();
  double hi = std::numeric_limits<double>::max();
  bool lo_open = false;  ///< (lo, ... instead of [lo, ...
  bool hi_open = false;  ///< ..., hi) instead of ..., hi]

  /// True for a finite v inside the interval (NaN and infinities are never inside).
  bool contains(double v) const;
  /// "[0, 1]", "(0, 10]", "any finite number" (for the full double range).
  std::string text() const;
};
/// [lo, hi].
inline Range closed(double lo, double hi) { return Range{lo, hi, false, false}; }
/// (lo, hi].
inline Range leftOpen(double lo, double hi) { return Range{lo, hi, true, false}; }
/// (lo, hi).
inline Range open(double lo, double hi) { return Range{lo, hi, true, true}; }
/// Any finite number.
inline Range anyFinite() { return Range{}; }

enum class Kind {
  kReal,        ///< a finite number
  kInt,         ///< an integral number (2, 2.0 and 2e0 are 2; 2.5 is refused)
  kBool,        ///< true / false
  kString,      ///< free text
  kChoice,      ///< one of `choices`
  kRealList,    ///< a list of numbers (fixed `size`, or `min_size`..`max_size`)
  kIntList,     ///< a list of integers
  kStringList,  ///< a list of strings (each one of `choices` when given)
  kSection,     ///< a map of further keys (documentation only; the reader recurses)
  kExternal,    ///< read by the caller's own code (a list of records); the reader only
                ///< accepts the key, the printer documents it
};
const char* kindName(Kind kind);

/// A field's value in file units.
using Value =
    std::variant<double, bool, std::string, std::vector<double>, std::vector<std::string>>;

/// One setting. `get`/`set` see the struct as void* (the typed builder below fills them);
/// `set` receives a value already checked against the kind, range and choices; it may throw
/// std::invalid_argument("<rule>") for a check of its own (the reader adds the key).
struct FieldInfo {
  std::string key;  ///< dotted path inside the section, e.g. "grid.resolution"
  Kind kind = Kind::kReal;
  std::string unit;                   ///< "m", "s", "Hz", "deg", "" (dimensionless)
  std::string doc;                    ///< one sentence: what it does
  Range range;                        ///< numbers and every list element (unless `element_ranges`)
  std::vector<Range> element_ranges;  ///< per element of a fixed-size list (optional)
  std::size_t size = 0;               ///< fixed list length (0: min_size..max_size)
  std::size_t min_size = 0, max_size = 0;
  std::vector<std::string> choices;  ///< kChoice, kStringList (empty: any text)
  bool non_empty = false;            ///< kString: "" is refused
  /// Another spelling of the field with this key (e.g. `*_deg` for `*_rad`): read like any
  /// key, documented, but neither printed by printYaml nor validated twice.
  std::string alias_of;
  /// A rule of the field's own beyond kind, range and choices (a source spec's syntax, an
  /// existing file): returns what the value must be ("an existing file (no such file)") when it
  /// breaks the rule. Run by the reader, the text reader and the validator alike.
  std::function<std::optional<std::string>(const Value&)> check;
  /// What `check` demands, as the field's whole rule ("an existing readable file"); replaces
  /// the kind's generic rule in messages and printers.
  std::string check_doc;
  /// An optional setting (a std::optional member): false while unset; the validator then
  /// skips the field and the printers show its `unset_text`.
  std::function<bool(const void*)> present;
  std::string unset_text = "unset";
  std::function<Value(const void*)> get;
  std::function<void(void*, const Value&)> set;

  /// "a finite number in (0, 10]", "an integer in [2, 4096]", "one of linear, cubic", ...
  std::string rule() const;
};

/// Reads `section` (a YAML map, or null/undefined for "all defaults") into `object` through
/// `fields`. `path` is the section's key path for messages ("mapping", "vision.tracker").
/// Keys of kExternal fields are accepted and left to the caller.
/// @throws std::invalid_argument as described in the file comment.
void readYaml(const std::vector<FieldInfo>& fields, const YAML::Node& section,
              const std::string& path, void* object);

/// Checks every field of `object` against its range / choices / size.
/// @return empty when all are valid, else "<path>.<key> = <value>: must be <rule>".
std::optional<std::string> validate(const std::vector<FieldInfo>& fields, const void* object,
                                    const std::string& path);

/// The effective values as YAML under `path` (nested maps for dotted keys), each line
/// commented with unit and range: `  resolution: 1  # [m] a finite number in (0, 10]`.
std::string printYaml(const std::vector<FieldInfo>& fields, const void* object,
                      const std::string& path);

/// A Markdown table: | key | default | unit | range | meaning |, keys prefixed with `path`.
std::string printMarkdown(const std::vector<FieldInfo>& fields, const void* object,
                          const std::string& path);

/// A value formatted as in the printers: numbers with up to 10 significant digits, lists in
/// brackets.
std::string formatValue(const Value& value);

/// Sets one field from a text value as written on a command line (`--duration 20`): numbers
/// must be the whole text in decimal notation (`20`, `2.5e1`; not `0x14`, `20s`, `nan`, `inf`,
/// `1e999`, ``), booleans `true` / `false`, lists of names one element per call (appended to
/// the list; the list's rule is checked on the result). Then the field's range, choices and
/// `check` apply, as in readYaml.
/// @throws std::invalid_argument "<key> = <text>: must be <rule>" (`key` is the field's key,
///         e.g. "--duration").
void setFromText(const FieldInfo& field, const std::string& text, void* object);

/// The field of `fields` with key `key`, or null.
const FieldInfo* findField(const std::vector<FieldInfo>& fields, const std::string& key);

/// Reads a whole text file for a loader. Refuses (std::invalid_argument, one line starting with
/// the path) what cannot be a config or scenario file before reading it: a missing path, a
/// directory, a device or pipe (/dev/zero would never end), a file larger than `max_bytes`, a
/// read error (EIO, permission), and content with NUL bytes (binary data).
/// Message: "<path>: cannot open the <what>: <reason>" (missing, directory, device, too large)
/// or "<path>: cannot read the <what>: <reason>" (read error, binary data).
std::string readTextFile(const std::string& path, const std::string& what,
                         std::size_t max_bytes = 16u << 20);

/// Parses `text` as one YAML document, for every loader instead of YAML::Load / YAML::LoadAll.
/// yaml-cpp 0.7 (Debian 12) has two traps this avoids: YAML::LoadAll never returns on text
/// its parser cannot place (a stray `,` at the start of a line: every call yields another
/// null document without consuming the token, so it grows memory until killed; found by
/// fuzz_app_config and fuzz_scenario), and YAML::Load returns a null node for that text, as
/// if the file were empty. Here the document loop is bounded, and a parse that also stops
/// after `max_nodes` nodes (a document of a few KiB never comes near the default).
/// @return the document; a null node for empty text or text with only comments.
/// @throws YAML::ParserException (with line and column, so each loader formats it as its
///         other syntax errors): a second document (after `---`), a token the parser cannot
///         place, more than `max_nodes` nodes, or any syntax error of yaml-cpp's own.
YAML::Node loadYamlDocument(const std::string& text, std::size_t max_nodes = 1000000);

/// Builds the field list of a struct S. References are obtained through accessors
/// (`[](S& s) -> double& { return s.grid.resolution; }`) so nested members work.
template <class S>
class Fields {
 public:
  /// A number: floating-point members are kReal, integral ones kInt. `scale` converts the
  /// file's unit into the member's (e.g. pi/180 for a `_deg` key stored in radians); the range
  /// is in file units. Integer ranges are clipped to what the member type can hold.
  template <class Ref>
  Fields& number(std::string key, Ref ref, std::string unit, Range range, std::string doc,
                 double scale = 1.0) {
    using T = std::remove_reference_t<decltype(ref(std::declval<S&>()))>;
    static_assert(std::is_arithmetic_v<T> && !std::is_same_v<T, bool>,
                  "number(): arithmetic member");
    FieldInfo f = base(std::move(key), std::move(unit), std::move(doc));
    f.range = range;
    if constexpr (std::is_integral_v<T>) {
      f.kind = Kind::kInt;
      f.range.lo = std::max(f.range.lo, static_cast<double>(std::numeric_limits<T>::min()));
      f.range.hi = std::min(f.range.hi, static_cast<double>(std::numeric_limits<T>::max()));
    } else {
      f.kind = Kind::kReal;
    }
    f.get = [ref, scale](const void* o) -> Value {
      return static_cast<double>(ref(*const_cast<S*>(static_cast<const S*>(o)))) / scale;
    };
    f.set = [ref, scale](void* o, const Value& v) {
      ref(*static_cast<S*>(o)) = static_cast<T>(std::get<double>(v) * scale);
    };
    list_.push_back(std::move(f));
    return *this;
  }

  /// An optional number (a std::optional<T> member): unset by default, validated only when
  /// set; `unset_text` is what the printers show for "not given" (e.g. "the scenario's").
  template <class Ref>
  Fields& optionalNumber(std::string key, Ref ref, std::string unit, Range range, std::string doc,
                         std::string unset_text, double scale = 1.0) {
    using O = std::remove_reference_t<decltype(ref(std::declval<S&>()))>;
    using T = typename O::value_type;
    static_assert(std::is_floating_point_v<T>, "optionalNumber(): std::optional<floating point>");
    FieldInfo f = base(std::move(key), std::move(unit), std::move(doc));
    f.kind = Kind::kReal;
    f.range = range;
    f.unset_text = std::move(unset_text);
    f.present = [ref](const void* o) {
      return ref(*const_cast<S*>(static_cast<const S*>(o))).has_value();
    };
    f.get = [ref, scale](const void* o) -> Value {
      const O& v = ref(*const_cast<S*>(static_cast<const S*>(o)));
      return v ? static_cast<double>(*v) / scale : 0.0;
    };
    f.set = [ref, scale](void* o, const Value& v) {
      ref(*static_cast<S*>(o)) = static_cast<T>(std::get<double>(v) * scale);
    };
    list_.push_back(std::move(f));
    return *this;
  }

  template <class Ref>
  Fields& flag(std::string key, Ref ref, std::string doc) {
    FieldInfo f = base(std::move(key), "", std::move(doc));
    f.kind = Kind::kBool;
    f.get = [ref](const void* o) -> Value {
      return static_cast<bool>(ref(*const_cast<S*>(static_cast<const S*>(o))));
    };
    f.set = [ref](void* o, const Value& v) { ref(*static_cast<S*>(o)) = std::get<bool>(v); };
    list_.push_back(std::move(f));
    return *this;
  }

  template <class Ref>
  Fields& text(std::string key, Ref ref, std::string doc, bool non_empty = false) {
    FieldInfo f = base(std::move(key), "", std::move(doc));
    f.kind = Kind::kString;
    f.non_empty = non_empty;
    f.get = [ref](const void* o) -> Value {
      return std::string(ref(*const_cast<S*>(static_cast<const S*>(o))));
    };
    f.set = [ref](void* o, const Value& v) { ref(*static_cast<S*>(o)) = std::get<std::string>(v); };
    list_.push_back(std::move(f));
    return *this;
  }

  /// A name from a fixed set, stored as any type E (an enum, a string).
  template <class Ref, class E>
  Fields& choice(std::string key, Ref ref, std::vector<std::pair<std::string, E>> options,
                 std::string doc) {
    FieldInfo f = base(std::move(key), "", std::move(doc));
    f.kind = Kind::kChoice;
    for (const auto& [name, value] : options) f.choices.push_back(name);
    f.get = [ref, options](const void* o) -> Value {
      const auto& cur = ref(*const_cast<S*>(static_cast<const S*>(o)));
      for (const auto& [name, value] : options)
        if (value == cur) return name;
      return std::string("<not one of the choices>");
    };
    f.set = [ref, options](void* o, const Value& v) {
      for (const auto& [name, value] : options)
        if (name == std::get<std::string>(v)) ref(*static_cast<S*>(o)) = value;
    };
    list_.push_back(std::move(f));
    return *this;
  }

  /// A fixed-length list of numbers held in any indexable member (Eigen vector, std::array).
  /// `element_ranges` (optional, one per element) override `range`.
  template <class Ref>
  Fields& vector(std::string key, Ref ref, std::size_t size, std::string unit, Range range,
                 std::string doc, double scale = 1.0, std::vector<Range> element_ranges = {}) {
    using V = std::remove_reference_t<decltype(ref(std::declval<S&>()))>;
    using T = std::remove_cv_t<std::remove_reference_t<decltype(std::declval<V&>()[0])>>;
    FieldInfo f = base(std::move(key), std::move(unit), std::move(doc));
    f.kind = std::is_integral_v<T> ? Kind::kIntList : Kind::kRealList;
    f.size = size;
    f.range = range;
    f.element_ranges = std::move(element_ranges);
    f.get = [ref, size, scale](const void* o) -> Value {
      const auto& v = ref(*const_cast<S*>(static_cast<const S*>(o)));
      std::vector<double> out(size);
      for (std::size_t i = 0; i < size; ++i) out[i] = static_cast<double>(v[i]) / scale;
      return out;
    };
    f.set = [ref, size, scale](void* o, const Value& val) {
      auto& v = ref(*static_cast<S*>(o));
      const auto& in = std::get<std::vector<double>>(val);
      for (std::size_t i = 0; i < size; ++i) v[i] = static_cast<T>(in[i] * scale);
    };
    list_.push_back(std::move(f));
    return *this;
  }

  /// A list of names of variable length `min_size`..`max_size`, converted by `get`/`set`
  /// (e.g. an enum list, COCO class names).
  Fields& names(std::string key, std::size_t min_size, std::size_t max_size,
                std::vector<std::string> choices, std::string doc,
                std::function<std::vector<std::string>(const S&)> get,
                std::function<void(S&, const std::vector<std::string>&)> set) {
    FieldInfo f = base(std::move(key), "", std::move(doc));
    f.kind = Kind::kStringList;
    f.min_size = min_size;
    f.max_size = max_size;
    f.choices = std::move(choices);
    f.get = [get](const void* o) -> Value { return get(*static_cast<const S*>(o)); };
    f.set = [set](void* o, const Value& v) {
      set(*static_cast<S*>(o), std::get<std::vector<std::string>>(v));
    };
    list_.push_back(std::move(f));
    return *this;
  }

  /// A field with hand-written conversion (a value that maps onto two members, ...). `set`
  /// may throw std::invalid_argument("<rule>").
  Fields& custom(FieldInfo f, std::function<Value(const S&)> get,
                 std::function<void(S&, const Value&)> set) {
    f.get = [get](const void* o) -> Value { return get(*static_cast<const S*>(o)); };
    f.set = [set](void* o, const Value& v) { set(*static_cast<S*>(o), v); };
    list_.push_back(std::move(f));
    return *this;
  }

  /// Documents a sub-map (its keys are the fields "key.*"); optional, for the printers.
  Fields& section(std::string key, std::string doc) {
    FieldInfo f = base(std::move(key), "", std::move(doc));
    f.kind = Kind::kSection;
    list_.push_back(std::move(f));
    return *this;
  }

  /// A key read by the caller's own code (e.g. a list of obstacle records).
  Fields& external(std::string key, std::string doc) {
    FieldInfo f = base(std::move(key), "", std::move(doc));
    f.kind = Kind::kExternal;
    list_.push_back(std::move(f));
    return *this;
  }

  /// Adds a rule of its own to the field added last (see FieldInfo::check); `doc` describes
  /// the whole rule ("an existing readable file").
  Fields& check(std::string doc, std::function<std::optional<std::string>(const Value&)> rule) {
    list_.back().check_doc = std::move(doc);
    list_.back().check = std::move(rule);
    return *this;
  }

  /// Marks the field added last as another spelling of `primary_key`.
  Fields& aliasOf(std::string primary_key) {
    list_.back().alias_of = std::move(primary_key);
    return *this;
  }

  const std::vector<FieldInfo>& list() const { return list_; }

  void read(const YAML::Node& section, const std::string& path, S& object) const {
    readYaml(list_, section, path, &object);
  }
  std::optional<std::string> check(const S& object, const std::string& path) const {
    return validate(list_, &object, path);
  }

 private:
  static FieldInfo base(std::string key, std::string unit, std::string doc) {
    FieldInfo f;
    f.key = std::move(key);
    f.unit = std::move(unit);
    f.doc = std::move(doc);
    return f;
  }
  std::vector<FieldInfo> list_;
};

}  // namespace cinepilot::config
