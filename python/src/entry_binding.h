// A scene entry or table as a Python class: its keys as attributes that name themselves in
// errors ("Puff.radius: expected a number, got str 'x'"), keyword construction that lists the
// keys it knows, and a repr that reads as the call that makes it.
#pragma once

#include "pyroclast/scene_file.h"
#include "pyroclast/scene_keys.h"

#include <nanobind/nanobind.h>

#include <algorithm>
#include <cstdint>
#include <functional>
#include <list>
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

    /// An attribute for every key of the scene-key table's `section` that lives in C, but those
    /// in `except` (bound by hand): read as Python values (a choice as its name, an unset
    /// optional key as None) and type-checked when written; ranges are checked as a file's
    /// are, when the scene is validated or rendered.
    EntryBinding &keys(Section section, std::vector<std::string_view> except = {}) {
        // nanobind keeps the docstrings' pointers: they live as long as the module.
        static std::list<std::string> docs;
        for (const SceneKey *k : section_keys(section)) {
            if (!k->template lives_in<C>() || std::find(except.begin(), except.end(), k->name) != except.end())
                continue;
            const SceneKey &sk = *k;
            const std::string owner = keys_->owner;
            std::string doc = plain_text(sk.doc) + " (" + plain_text(sk.type_description());
            if (sk.format > 1)
                doc += "; scene format " + std::to_string(sk.format);
            docs.push_back(doc + ")");
            // The table's names are string literals.
            key(
                sk.name.data(), [&sk](const C &c) { return to_python(sk.get(c)); },
                [&sk, owner](C &c, nb::handle v) { set_from_python(sk, owner, c, v); }, docs.back().c_str());
        }
        return *this;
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
    static nb::object to_python(const KeyValue &v) {
        return std::visit(
            [](const auto &x) -> nb::object {
                using T = std::decay_t<decltype(x)>;
                if constexpr (std::is_same_v<T, std::monostate>)
                    return nb::none();
                else if constexpr (std::is_same_v<T, Imath::V2d>)
                    return nb::make_tuple(x.x, x.y);
                else
                    return nb::cast(x);
            },
            v);
    }

    // Sets `key` of c from a Python value, or raises TypeError (ValueError for a name that is
    // not one of a choice's) naming owner.key, what it takes and what it got.
    static void set_from_python(const SceneKey &key, const std::string &owner, C &c, nb::handle v) {
        const char *name = key.name.data();
        const std::string label = owner + "." + std::string(key.name);
        if (v.is_none() && std::holds_alternative<std::monostate>(key.get(C{})))
            return key.set(c, std::monostate{});
        switch (key.kind) {
        case KeyKind::Integer: {
            // Stored in a 32-bit member: a value it cannot hold is refused, the old one kept.
            const int64_t i = key_value<int64_t>(owner, name, v);
            const KeyValue before = key.get(c);
            key.set(c, i);
            if (key.get(c) != KeyValue(i)) {
                key.set(c, before);
                throw nb::type_error((label + ": expected " + (i < 0 ? "an integer >= 0" : "a smaller integer") +
                                      ", got int " + std::to_string(i))
                                         .c_str());
            }
            return;
        }
        case KeyKind::Number:
            return key.set(c, key_value<double>(owner, name, v));
        case KeyKind::Boolean:
            return key.set(c, key_value<bool>(owner, name, v));
        case KeyKind::Vec3:
        case KeyKind::Color:
            return key.set(c, key_value<Imath::V3d>(owner, name, v));
        case KeyKind::String:
        case KeyKind::ColorOrGrid:
            return key.set(c, key_value<std::string>(owner, name, v));
        case KeyKind::Temperature: {
            const auto T = key_value<std::pair<double, double>>(owner, name, v);
            return key.set(c, Imath::V2d(T.first, T.second));
        }
        case KeyKind::Choice: {
            const std::string text = key_value<std::string>(owner, name, v);
            std::string allowed;
            for (std::string_view choice : key.choices) {
                if (text == choice)
                    return key.set(c, text);
                allowed += (allowed.empty() ? "'" : ", '") + std::string(choice) + "'";
            }
            throw nb::value_error((label + ": expected one of " + allowed + ", got '" + text + "'").c_str());
        }
        }
    }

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
