#include <deal.II/base/exceptions.h>

#include <sable/core/statistics.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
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
  Statistics::resume(const std::string &filename, const unsigned int step)
  {
    if (filename.empty())
      return;
    std::vector<std::string> kept;
    {
      std::ifstream in(filename);
      std::string   line;
      // The header, then the rows up to and including the checkpoint's
      // step (the first column is the step).
      if (std::getline(in, line))
        kept.push_back(line);
      while (std::getline(in, line))
        {
          if (line.empty())
            continue;
          const std::string first = line.substr(0, line.find(','));
          if (std::stod(first) > step + 0.5)
            break;
          kept.push_back(line);
        }
    }
    std::string header;
    for (unsigned int i = 0; i < column_names.size(); ++i)
      header += (i ? "," : "") + column_names[i];
    AssertThrow(kept.empty() || kept[0] == header,
                dealii::ExcMessage(
                  "Statistics: <" + filename +
                  "> has other columns than the checkpoint; it belongs to "
                  "another run. Move it away to resume."));
    if (kept.empty())
      kept.push_back(header);
    const std::string tmp = filename + ".tmp";
    {
      std::ofstream out(tmp);
      for (const auto &line : kept)
        out << line << '\n';
      AssertThrow(out, dealii::ExcMessage("Cannot write <" + tmp + ">."));
    }
    std::filesystem::rename(tmp, filename);
    file.open(filename, std::ios::app);
    AssertThrow(file,
                dealii::ExcMessage("Cannot append to the statistics file <" +
                                   filename + ">."));
  }

  void
  Statistics::serialize(Archive &archive)
  {
    std::vector<std::pair<std::string, double>> values(last_row.begin(),
                                                       last_row.end());
    archive &column_names                      &values;
    if (archive.loading())
      last_row = std::map<std::string, double>(values.begin(), values.end());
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
