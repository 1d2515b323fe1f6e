#include "geosem/core/options.h"

#include <sstream>

namespace geosem {

std::string OptionSpec::Name() const {
  std::string n = flag.rfind("--", 0) == 0 ? flag.substr(2) : flag;
  for (char& c : n)
    if (c == '-') c = '_';
  return n;
}

std::string OptionSpec::ValueString() const {
  std::ostringstream os;
  std::visit(
      [&](auto* p) {
        using T = std::remove_pointer_t<decltype(p)>;
        if constexpr (std::is_same_v<T, bool>) os << (*p ? "True" : "False");
        else if constexpr (std::is_same_v<T, std::string>) os << '"' << *p << '"';
        else os << *p;
      },
      field);
  return os.str();
}

OptionList& OptionList::AppendHelp(const std::string& flag, const std::string& text) {
  for (auto& s : specs_)
    if (s.flag == flag) s.help += text;
  return *this;
}

const OptionSpec* OptionList::Find(const std::string& name) const {
  for (const auto& s : specs_)
    if (s.flag == name || s.Name() == name) return &s;
  return nullptr;
}

std::string OptionList::Describe() const {
  std::ostringstream os;
  for (const auto& s : specs_) os << "  " << s.Name() << "=" << s.ValueString() << "  " << s.help << "\n";
  return os.str();
}

}  // namespace geosem
