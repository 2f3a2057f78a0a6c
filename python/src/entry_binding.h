// A scene entry or table as a Python class: its keys as attributes that name themselves in
// errors ("Puff.radius: expected a number, got str 'x'"), keyword construction that lists the
// keys it knows, and a repr that reads as the call that makes it.
#pragma once

#include "pyroclast/scene_file.h"

#include <nanobind/nanobind.h>

#include <algorithm>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>
#include <vector>

namespace pyroclast::python {

namespace nb = nanobind;

/// What a key of type T takes, for error messages.
template <class T> const char *expected_value() {
    if constexpr (std::is_same_v<T, bool>)
        return "True or False";
    else if constexpr (std::is_floating_point_v<T>)
        return "a number";
    else if constexpr (std::is_integral_v<T> && std::is_unsigned_v<T>)
        return "an integer >= 0";
    else if constexpr (std::is_integral_v<T>)
        return "an integer";
    else if constexpr (std::is_same_v<T, std::string>)
        return "a string";
    else
        return "a sequence of 3 numbers";
}

/// `value` as a T, or a TypeError naming `owner`.`key`, what it takes and what it got.
template <class T> T key_value(const std::string &owner, const char *key, nb::handle value) {
    T out{};
    if (!nb::try_cast(value, out))
        throw nb::type_error((owner + "." + key + ": expected " + expected_value<T>() + ", got " +
                              nb::type_name(value.type()).c_str() + " " + nb::repr(value).c_str())
                                 .c_str());
    return out;
}

/// Binds class C under `name`: key() adds an attribute, init() a keyword constructor over the
/// keys, and the class gets a repr of every key in the order they were added.
template <class C> class EntryBinding {
  public:
    using Setter = std::function<void(C &, nb::handle)>;

    EntryBinding(nb::module_ &m, const char *name, const char *doc)
        : cls_(m, name, doc), keys_(std::make_shared<Keys>()) {
        keys_->owner = name;
        std::shared_ptr<Keys> keys = keys_;
        cls_.def("__repr__", [keys](nb::handle self) {
            std::string out = "pyroclast." + keys->owner + "(";
            for (size_t i = 0; i < keys->names.size(); ++i)
                out += (i ? ", " : "") + keys->names[i] + "=" + nb::repr(self.attr(keys->names[i].c_str())).c_str();
            return out + ")";
        });
    }

    /// An attribute for the member `member`: read as it is, written through key_value<T>.
    template <class T> EntryBinding &key(const char *name, T C::*member, const char *doc = "") {
        const std::string owner = keys_->owner;
        return key(
            name, [member](const C &c) { return c.*member; },
            [member, owner, name](C &c, nb::handle v) { c.*member = key_value<T>(owner, name, v); }, doc);
    }

    /// An attribute for a member that is itself an entry (a Points' puff): read by reference,
    /// so that `points.puff.radius = 2` changes the points' puff.
    template <class T> EntryBinding &nested(const char *name, T C::*member, const char *doc = "") {
        const std::string owner = keys_->owner;
        Setter set = [member, owner, name](C &c, nb::handle v) { c.*member = key_value<T>(owner, name, v); };
        cls_.def_prop_rw(
            name, [member](C &c) -> T & { return c.*member; }, [set](C &c, nb::handle v) { set(c, v); },
            nb::rv_policy::reference_internal, nb::for_setter(nb::arg("value").none()), doc);
        keys_->names.push_back(name);
        keys_->setters.push_back(std::move(set));
        return *this;
    }

    /// An attribute for an enum member, read and written as the scene file's names of its
    /// `values` (to_string); any other string is a ValueError that lists them.
    template <class E> EntryBinding &choice(const char *name, E C::*member, std::vector<E> values, const char *doc = "") {
        const std::string owner = keys_->owner;
        return key(
            name, [member](const C &c) { return std::string(to_string(c.*member)); },
            [member, owner, name, values](C &c, nb::handle v) {
                const auto text = key_value<std::string>(owner, name, v);
                std::string allowed;
                for (E e : values) {
                    if (text == to_string(e)) {
                        c.*member = e;
                        return;
                    }
                    allowed += (allowed.empty() ? "'" : ", '") + std::string(to_string(e)) + "'";
                }
                throw nb::value_error((owner + "." + name + ": expected one of " + allowed + ", got '" + text + "'").c_str());
            },
            doc);
    }

    /// An attribute with its own getter and setter (a choice of strings, a file and its path).
    template <class Get> EntryBinding &key(const char *name, Get get, Setter set, const char *doc = "") {
        cls_.def_prop_rw(name, get, [set](C &c, nb::handle v) { set(c, v); }, nb::for_setter(nb::arg("value").none()),
                         doc);
        keys_->names.push_back(name);
        keys_->setters.push_back(std::move(set));
        return *this;
    }

    /// `C(*args, **kwargs)`: a default C (`make()`), then the positional values to the keys
    /// `positional` in order, then each keyword to its key; `required` keys must be given.
    EntryBinding &init(std::function<C()> make, std::vector<std::string> positional,
                       std::vector<std::string> required = {}) {
        std::shared_ptr<Keys> keys = keys_;
        std::string doc = keys->owner + "(";
        for (size_t i = 0; i < keys->names.size(); ++i)
            doc += (i ? ", " : "") + keys->names[i];
        doc += "): every key by keyword";
        if (!positional.empty()) {
            doc += "; the first by position:";
            for (const auto &p : positional)
                doc += " " + p;
        }
        if (!required.empty()) {
            doc += "; required:";
            for (const auto &r : required)
                doc += " " + r;
        }
        cls_.def(
            "__init__",
            [keys, make, positional, required](C *self, nb::args args, nb::kwargs kwargs) {
                C c = make();
                std::vector<std::string> given;
                if (args.size() > positional.size())
                    throw nb::type_error((keys->owner + "() takes at most " + std::to_string(positional.size()) +
                                          " values by position, got " + std::to_string(args.size()))
                                             .c_str());
                for (size_t i = 0; i < args.size(); ++i) {
                    keys->set(c, positional[i], args[i]);
                    given.push_back(positional[i]);
                }
                for (auto [k, v] : kwargs) {
                    const std::string name = nb::cast<std::string>(k);
                    for (const auto &g : given)
                        if (g == name)
                            throw nb::type_error((keys->owner + "() got " + name + " twice").c_str());
                    keys->set(c, name, v);
                    given.push_back(name);
                }
                for (const auto &r : required)
                    if (std::find(given.begin(), given.end(), r) == given.end())
                        throw nb::type_error((keys->owner + "() needs " + r).c_str());
                new (self) C(std::move(c));
            },
            doc.c_str());
        return *this;
    }

    nb::class_<C> &cls() { return cls_; }

  private:
    struct Keys {
        std::string owner;
        std::vector<std::string> names;
        std::vector<Setter> setters;

        void set(C &c, const std::string &name, nb::handle v) const {
            for (size_t i = 0; i < names.size(); ++i)
                if (names[i] == name)
                    return setters[i](c, v);
            std::vector<std::string_view> valid(names.begin(), names.end());
            const std::string near = closest_name(name, valid);
            std::string all;
            for (const auto &n : names)
                all += (all.empty() ? "" : ", ") + n;
            throw nb::type_error((owner + "() has no key '" + name + "'" +
                                  (near.empty() ? "" : " (did you mean '" + near + "'?)") + "; its keys: " + all)
                                     .c_str());
        }
    };

    nb::class_<C> cls_;
    std::shared_ptr<Keys> keys_;
};

} // namespace pyroclast::python
