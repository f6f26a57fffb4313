#include <deal.II/base/exceptions.h>

#include <sable/core/statistics.h>

#include <algorithm>
#include <iomanip>
#include <sstream>

namespace Sable
{
  std::string
  six_digits(const double x)
  {
    std::ostringstream s;
    s << std::setprecision(6) << x;
    return s.str();
  }

  void
  Statistics::open(const std::string &filename)
  {
    if (filename.empty())
      return;
    file.open(filename);
    AssertThrow(file,
                dealii::ExcMessage("Cannot write the statistics file <" +
                                   filename + ">."));
  }

  void
  Statistics::add(const std::string &column, const double value)
  {
    if (last_row.empty() &&
        std::find(column_names.begin(), column_names.end(), column) ==
          column_names.end())
      column_names.push_back(column);
    row[column] = value;
  }

  void
  Statistics::end_row()
  {
    const bool first = last_row.empty();
    if (file.is_open())
      {
        if (first)
          for (unsigned int i = 0; i < column_names.size(); ++i)
            file << (i ? "," : "") << column_names[i];
        if (first)
          file << '\n';
        file << std::setprecision(10);
        for (unsigned int i = 0; i < column_names.size(); ++i)
          {
            const auto it = row.find(column_names[i]);
            AssertThrow(it != row.end(),
                        dealii::ExcMessage("Statistics: the column <" +
                                           column_names[i] +
                                           "> has no value in this row."));
            file << (i ? "," : "") << it->second;
          }
        file << std::endl;
      }
    last_row = row;
    row.clear();
  }

  double
  Statistics::last(const std::string &column) const
  {
    const auto it = last_row.find(column);
    AssertThrow(it != last_row.end(),
                dealii::ExcMessage("Statistics: no column <" + column + ">."));
    return it->second;
  }
} // namespace Sable
