// Settings as users name them, declared once beside their options struct: the flag ("--voxel"),
// its help, and the field it sets. The field's value when the list is made is the default that
// every front end shows: the CLI turns a list into flags (apps/geosem/cli_util.h AddFlags, with
// CLI11), the Python module into keyword arguments (the flag without "--", "-" as "_": voxel,
// max_weight) and into its docstrings. So no default is written twice, and a setting is named
// the same everywhere (library messages name it by its flag).
#pragma once

#include <string>
#include <variant>
#include <vector>

namespace geosem {

struct OptionSpec {
  std::string flag;  // "--voxel"
  std::string help;  // "Voxel size in metres"
  std::variant<double*, int*, bool*, std::string*> field;

  std::string Name() const;          // the keyword: "max_weight" for "--max-weight"
  std::string ValueString() const;   // the field's current value, e.g. "0.03"
};

class OptionList {
 public:
  template <typename T>
  OptionList& Add(const std::string& flag, const std::string& help, T* field) {
    specs_.push_back({flag, help, field});
    return *this;
  }
  // A front end's note after a setting's help (e.g. what the CLI does when it is not given).
  OptionList& AppendHelp(const std::string& flag, const std::string& text);
  const std::vector<OptionSpec>& specs() const { return specs_; }
  // By flag ("--max-weight") or keyword ("max_weight"); nullptr when not declared.
  const OptionSpec* Find(const std::string& name) const;
  // One line per setting, "  keyword=default  help" (docstrings).
  std::string Describe() const;

 private:
  std::vector<OptionSpec> specs_;
};

}  // namespace geosem
