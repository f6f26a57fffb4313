#ifndef sable_core_archive_h
#define sable_core_archive_h

#include <deal.II/base/exceptions.h>
#include <deal.II/base/tensor.h>

#include <cstdint>
#include <istream>
#include <ostream>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

namespace Sable
{
  /**
   * A binary archive for checkpoints: one function `a & x & y` both saves
   * and loads, so that what is written and what is read back cannot drift
   * apart. Values are stored bit for bit (a restart must continue exactly).
   * Handles arithmetic types, enums, strings, std::pair, std::vector and
   * dealii::Tensor<1,dim>.
   */
  class Archive
  {
  public:
    /** An archive that writes to @p out. */
    explicit Archive(std::ostream &out)
      : out(&out)
    {}

    /** An archive that reads from @p in. */
    explicit Archive(std::istream &in)
      : in(&in)
    {}

    /** True when this archive reads. */
    bool
    loading() const
    {
      return in != nullptr;
    }

    /** Save or load one arithmetic or enum value. */
    template <typename T>
    std::enable_if_t<std::is_arithmetic_v<T> || std::is_enum_v<T>, Archive &>
    operator&(T &x)
    {
      if (in)
        {
          in->read(reinterpret_cast<char *>(&x), sizeof(T));
          AssertThrow(*in,
                      dealii::ExcMessage(
                        "Checkpoint: the file ends early (it was written by "
                        "another version of Sable, or is damaged)."));
        }
      else
        out->write(reinterpret_cast<const char *>(&x), sizeof(T));
      return *this;
    }

    /** Save or load a string. */
    Archive &
    operator&(std::string &s)
    {
      std::uint64_t n = s.size();
      *this        &n;
      s.resize(n);
      if (in)
        in->read(s.data(), n);
      else
        out->write(s.data(), n);
      return *this;
    }

    /** Save or load a pair. */
    template <typename A, typename B>
    Archive &
    operator&(std::pair<A, B> &p)
    {
      return *this & p.first & p.second;
    }

    /** Save or load a tensor. */
    template <int dim>
    Archive &
    operator&(dealii::Tensor<1, dim> &t)
    {
      for (unsigned int d = 0; d < dim; ++d)
        *this &t[d];
      return *this;
    }

    /** Save or load a vector of any of the above. */
    template <typename T>
    Archive &
    operator&(std::vector<T> &v)
    {
      std::uint64_t n = v.size();
      *this        &n;
      v.resize(n);
      for (auto &x : v)
        *this &x;
      return *this;
    }

    /** std::vector<bool> has no references to its elements. */
    Archive &
    operator&(std::vector<bool> &v)
    {
      std::vector<char> c(v.begin(), v.end());
      *this            &c;
      v.assign(c.begin(), c.end());
      return *this;
    }

  private:
    std::ostream *out = nullptr;
    std::istream *in  = nullptr;
  };
} // namespace Sable

#endif
