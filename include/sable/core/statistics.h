#ifndef sable_core_statistics_h
#define sable_core_statistics_h

#include <sable/core/archive.h>

#include <fstream>
#include <map>
#include <string>
#include <vector>

namespace Sable
{
  /**
   * @p x with six significant digits: the precision of the test suite's
   * 'output' files and of the messages that quote a measured value.
   */
  std::string
  six_digits(const double x);

  /**
   * One row per time step of named columns, written to a CSV file as the run
   * goes (flushed every row, so a killed run keeps its history). The columns
   * are fixed by the first row; every later row must set the same columns.
   */
  class Statistics
  {
  public:
    /** Open @p filename for writing (rank 0 only; others pass ""). */
    void
    open(const std::string &filename);

    /**
     * Continue @p filename after a restart from the checkpoint of step
     * @p step (rank 0 only; others pass ""): the rows written after it (by
     * the run that was interrupted) are dropped, atomically, and new rows
     * are appended. Call after serialize() has loaded the columns.
     */
    void
    resume(const std::string &filename, const unsigned int step);

    /** Save or load the columns and the last row (bit for bit). */
    void
    serialize(Archive &archive);

    /** Set a value of the current row. */
    void
    add(const std::string &column, const double value);

    /** Write the current row and start a new one. */
    void
    end_row();

    /** The value of @p column in the last completed row. */
    double
    last(const std::string &column) const;

    /** The names of the columns in order. */
    const std::vector<std::string> &
    columns() const
    {
      return column_names;
    }

  private:
    std::ofstream                 file;
    std::vector<std::string>      column_names;
    std::map<std::string, double> row;
    std::map<std::string, double> last_row;
  };
} // namespace Sable

#endif
