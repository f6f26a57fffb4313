#ifndef sable_core_plugin_registry_h
#define sable_core_plugin_registry_h

#include <deal.II/base/exceptions.h>
#include <deal.II/base/parameter_handler.h>

#include <functional>
#include <map>
#include <memory>
#include <string>

namespace Sable
{
  /**
   * A registry of the plugins that implement one interface. Every plugin
   * registers itself from its own translation unit (SABLE_REGISTER_PLUGIN), so
   * adding a model means adding one file. The registry lives in the shared
   * library, which keeps the static registration objects alive at link time.
   *
   * A plugin class provides a default constructor, a static
   * declare_parameters(ParameterHandler &) that declares its entries inside the
   * subsection that has its name, and a member parse_parameters().
   */
  template <class Interface>
  class PluginRegistry
  {
  public:
    /** How one plugin is declared and created. */
    struct Entry
    {
      std::string                                     description;
      std::function<void(dealii::ParameterHandler &)> declare;
      std::function<std::unique_ptr<Interface>()>     create;
    };

    /** Add a plugin under @p name. Called by the registration macro. */
    static bool
    add(const std::string &name, const Entry &entry)
    {
      entries().emplace(name, entry);
      return true;
    }

    /** The names, separated by '|', for a Patterns::Selection. */
    static std::string
    names()
    {
      std::string out;
      for (const auto &e : entries())
        out += (out.empty() ? "" : "|") + e.first;
      return out;
    }

    /** One line per plugin, "name: description", for the help text. */
    static std::string
    descriptions()
    {
      std::string out;
      for (const auto &e : entries())
        out += "\n  " + e.first + ": " + e.second.description;
      return out;
    }

    /**
     * Declare the entries of every plugin, each in a subsection named after
     * the plugin (with the first letter capitalised, as the prm reads).
     */
    static void
    declare_all(dealii::ParameterHandler &prm)
    {
      for (const auto &e : entries())
        {
          prm.enter_subsection(subsection_name(e.first));
          e.second.declare(prm);
          prm.leave_subsection();
        }
    }

    /** Create the plugin @p name; it has not yet parsed its parameters. */
    static std::unique_ptr<Interface>
    create(const std::string &name)
    {
      const auto it = entries().find(name);
      AssertThrow(it != entries().end(),
                  dealii::ExcMessage("There is no plugin named <" + name +
                                     ">. Known names: " + names()));
      return it->second.create();
    }

    /** The prm subsection that holds the entries of plugin @p name. */
    static std::string
    subsection_name(const std::string &name)
    {
      std::string s = name;
      if (!s.empty())
        s[0] = static_cast<char>(std::toupper(s[0]));
      return s;
    }

  private:
    static std::map<std::string, Entry> &
    entries()
    {
      static std::map<std::string, Entry> map;
      return map;
    }
  };
} // namespace Sable

#define SABLE_CONCAT_IMPL(a, b) a##b
#define SABLE_CONCAT(a, b) SABLE_CONCAT_IMPL(a, b)

/**
 * Register the class template @p classname (templated on dim) as a plugin of
 * the interface template @p interface under @p name, for dim = 2 and 3.
 */
#define SABLE_REGISTER_PLUGIN(interface, classname, name, description) \
  namespace                                                            \
  {                                                                    \
    const bool SABLE_CONCAT(sable_registered_2d_, __LINE__) =          \
      ::Sable::PluginRegistry<interface<2>>::add(                      \
        name,                                                          \
        {description,                                                  \
         &classname<2>::declare_parameters,                            \
         []() -> std::unique_ptr<interface<2>> {                       \
           return std::make_unique<classname<2>>();                    \
         }});                                                          \
    const bool SABLE_CONCAT(sable_registered_3d_, __LINE__) =          \
      ::Sable::PluginRegistry<interface<3>>::add(                      \
        name,                                                          \
        {description,                                                  \
         &classname<3>::declare_parameters,                            \
         []() -> std::unique_ptr<interface<3>> {                       \
           return std::make_unique<classname<3>>();                    \
         }});                                                          \
  }

#endif
