// CSV text of numeric columns, in bulk, with Python's exact number text:
// floats as repr() writes them (the shortest string that reads back to the
// same double), integers in decimal. Host-side I/O only (replay, verify):
// the firmware never formats text.
//
// repr's rule (CPython pystrtod.c, 'r' format): the shortest round-trip
// digits d1..dn with the decimal point after decpt digits; exponent form
// d1.d2..dn e+XX (at least two exponent digits) when decpt <= -4 or
// decpt > 16, else positional with at least one digit after the point.
// std::to_chars(scientific) gives the same shortest, closest digits.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <charconv>
#include <cstring>
#include <stdexcept>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>
#include <vector>

namespace py = pybind11;

namespace {

// Write repr(x) at p; returns the end. At most 25 characters.
char* put_repr(char* p, double x) {
  if (x != x) {
    std::memcpy(p, "nan", 3);
    return p + 3;
  }
  if (x == __builtin_inf() || x == -__builtin_inf()) {
    if (x < 0) *p++ = '-';
    std::memcpy(p, "inf", 3);
    return p + 3;
  }
  char buf[40];
  const char* end = std::to_chars(buf, buf + sizeof buf, x, std::chars_format::scientific).ptr;
  const char* q = buf;
  if (*q == '-') {
    *p++ = '-';
    ++q;
  }
  // Mantissa digits (skip the point) up to 'e', then the exponent.
  char digits[24];
  int n = 0;
  for (; q < end && *q != 'e'; ++q) {
    if (*q != '.') digits[n++] = *q;
  }
  int exponent = 0;
  std::from_chars(q + 1 + (q[1] == '+' ? 1 : 0), end, exponent);
  const int decpt = exponent + 1;
  if (decpt <= -4 || decpt > 16) {
    *p++ = digits[0];
    if (n > 1) {
      *p++ = '.';
      std::memcpy(p, digits + 1, n - 1);
      p += n - 1;
    }
    *p++ = 'e';
    *p++ = exponent < 0 ? '-' : '+';
    const int e = exponent < 0 ? -exponent : exponent;
    if (e < 10) *p++ = '0';
    return std::to_chars(p, p + 4, e).ptr;
  }
  if (decpt <= 0) {
    *p++ = '0';
    *p++ = '.';
    for (int i = 0; i < -decpt; ++i) *p++ = '0';
    std::memcpy(p, digits, n);
    return p + n;
  }
  if (decpt < n) {
    std::memcpy(p, digits, decpt);
    p += decpt;
    *p++ = '.';
    std::memcpy(p, digits + decpt, n - decpt);
    return p + (n - decpt);
  }
  std::memcpy(p, digits, n);
  p += n;
  for (int i = n; i < decpt; ++i) *p++ = '0';
  *p++ = '.';
  *p++ = '0';
  return p;
}

template <typename T>
char* put_int(char* p, T v) {
  return std::to_chars(p, p + 24, v).ptr;
}

enum Kind { kF8, kI1, kU1, kU4, kI8 };

struct Column {
  Kind kind;
  const char* data;
  py::ssize_t stride;  // bytes from one row's value to the next (a column of a record array)
  // The previous row's float and its text: most output columns (estimates,
  // torques, z) hold one value for hundreds of ticks.
  uint64_t last_bits;
  int last_len;
  char last_text[32];
};

bool native_order(const py::array& a) {
  const std::string order = py::str(a.dtype().attr("byteorder"));
  const uint16_t one = 1;
  unsigned char low;
  std::memcpy(&low, &one, 1);
  return order == "=" || order == "|" || order == (low == 1 ? "<" : ">");
}

// Row i's value; memcpy because a packed record array's fields are unaligned.
template <typename T>
T load(const Column& c, py::ssize_t i) {
  T v;
  std::memcpy(&v, c.data + i * c.stride, sizeof v);
  return v;
}

Column column_of(const py::array& a, py::ssize_t n) {
  if (a.ndim() != 1 || a.shape(0) != n) throw std::invalid_argument("columns must be 1-D, equal length");
  if (!native_order(a)) throw std::invalid_argument("columns must be in native byte order");
  const char code = a.dtype().kind();
  const py::ssize_t size = a.itemsize();
  Column c = {kF8, static_cast<const char*>(a.data()), a.strides(0), 0, -1, {}};
  if (code == 'f' && size == 8) return c;
  c.kind = (code == 'i' && size == 1)   ? kI1
           : (code == 'u' && size == 1) ? kU1
           : (code == 'u' && size == 4) ? kU4
           : (code == 'i' && size == 8) ? kI8
           : (code == 'b' && size == 1) ? kU1
                                        : kF8;
  if (c.kind != kF8) return c;
  throw std::invalid_argument("unsupported column dtype (f8, i1, u1, u4, i8, bool)");
}

// Rows of the columns as CSV lines ("\n" after each), as bytes.
py::bytes format_rows(const std::vector<py::array>& arrays) {
  if (arrays.empty()) return py::bytes("");
  const py::ssize_t n = arrays[0].ndim() == 1 ? arrays[0].shape(0) : -1;
  std::vector<Column> cols;
  cols.reserve(arrays.size());
  for (const auto& a : arrays) cols.push_back(column_of(a, n));
  // 25 characters per float (repr's longest, "-2.2250738585072014e-308"),
  // 20 per integer, one separator or newline each.
  const size_t width = cols.size() * 26;
  PyObject* bytes = PyBytes_FromStringAndSize(nullptr, static_cast<py::ssize_t>(n * width));
  if (bytes == nullptr) throw py::error_already_set();
  char* const start = PyBytes_AS_STRING(bytes);
  size_t used = 0;
  {
    py::gil_scoped_release release;  // the bytes object is not shared yet
    char* p = start;
    for (py::ssize_t i = 0; i < n; ++i) {
      for (size_t k = 0; k < cols.size(); ++k) {
        if (k) *p++ = ',';
        Column& c = cols[k];
        switch (c.kind) {
          case kF8: {
            double x;
            std::memcpy(&x, c.data + i * c.stride, sizeof x);
            uint64_t bits;
            std::memcpy(&bits, &x, sizeof bits);
            if (c.last_len < 0 || bits != c.last_bits) {
              c.last_len = static_cast<int>(put_repr(c.last_text, x) - c.last_text);
              c.last_bits = bits;
            }
            std::memcpy(p, c.last_text, static_cast<size_t>(c.last_len));
            p += c.last_len;
            break;
          }
          case kI1: p = put_int(p, static_cast<int>(load<int8_t>(c, i))); break;
          case kU1: p = put_int(p, static_cast<unsigned>(load<uint8_t>(c, i))); break;
          case kU4: p = put_int(p, load<uint32_t>(c, i)); break;
          case kI8: p = put_int(p, load<int64_t>(c, i)); break;
        }
      }
      *p++ = '\n';
    }
    used = static_cast<size_t>(p - start);
  }
  if (_PyBytes_Resize(&bytes, static_cast<py::ssize_t>(used)) != 0) throw py::error_already_set();
  return py::reinterpret_steal<py::bytes>(bytes);
}

// A field the bulk parser accepts: [-]digits/point[e[+-]digits], whole.
// Anything else (whitespace, '+', inf, nan, quotes, underscores) makes the
// caller use Python's row parser, which decides exactly as it always did.
bool plain_number(const char* b, const char* e) {
  if (b == e) return false;
  for (const char* p = b; p < e; ++p) {
    const char c = *p;
    if (!((c >= '0' && c <= '9') || c == '.' || c == '-' || c == '+' || c == 'e' || c == 'E')) return false;
  }
  return *b != '+';
}

bool parse_double(const char* b, const char* e, double* out) {
  if (!plain_number(b, e)) return false;
  const auto r = std::from_chars(b, e, *out, std::chars_format::general);
  return r.ec == std::errc() && r.ptr == e;
}

// int(text) for 0 <= value < 2^63, digits only.
bool parse_count(const char* b, const char* e, int64_t* out) {
  if (b == e) return false;
  for (const char* p = b; p < e; ++p) {
    if (*p < '0' || *p > '9') return false;
  }
  const auto r = std::from_chars(b, e, *out);
  return r.ec == std::errc() && r.ptr == e;
}

// Rows of "t_us,theta,omega[,fresh]"-style lines (any column order, ncols
// fields each). Returns (t_us u4, theta f8, omega f8, fresh u1), or None when
// any line is not plainly valid. Blank lines are skipped, as csv does.
py::object parse_stream_rows(const py::bytes& data, int ncols, int t_col, int theta_col,
                             int omega_col, int fresh_col) {
  const std::string_view text(PyBytes_AS_STRING(data.ptr()),
                              static_cast<size_t>(PyBytes_GET_SIZE(data.ptr())));
  std::vector<uint32_t> t_us;
  std::vector<double> theta, omega;
  std::vector<uint8_t> fresh;
  bool ok = true;
  {
    py::gil_scoped_release release;
    const size_t guess = text.size() / 40 + 1;
    t_us.reserve(guess); theta.reserve(guess); omega.reserve(guess); fresh.reserve(guess);
    const char* p = text.data();
    const char* const end = p + text.size();
    std::vector<const char*> starts(static_cast<size_t>(ncols) + 1);
    while (ok && p < end) {
      const char* eol = static_cast<const char*>(std::memchr(p, '\n', static_cast<size_t>(end - p)));
      if (eol == nullptr) eol = end;
      const char* line_end = (eol > p && eol[-1] == '\r') ? eol - 1 : eol;
      if (line_end == p) {  // blank line
        p = eol + 1;
        continue;
      }
      int field = 0;
      starts[0] = p;
      for (const char* q = p; q < line_end; ++q) {
        if (*q == ',') {
          if (++field >= ncols) break;
          starts[static_cast<size_t>(field)] = q + 1;
        }
      }
      if (field != ncols - 1) {
        ok = false;
        break;
      }
      starts[static_cast<size_t>(ncols)] = line_end + 1;
      auto span = [&](int k) {
        return std::pair<const char*, const char*>(starts[static_cast<size_t>(k)],
                                                   starts[static_cast<size_t>(k) + 1] - 1);
      };
      int64_t t = 0, f = 1;
      double th = 0.0, om = 0.0;
      auto [tb, te] = span(t_col);
      auto [hb, he] = span(theta_col);
      auto [ob, oe] = span(omega_col);
      ok = parse_count(tb, te, &t) && parse_double(hb, he, &th) && parse_double(ob, oe, &om);
      if (ok && fresh_col >= 0) {
        auto [fb, fe] = span(fresh_col);
        ok = parse_count(fb, fe, &f) && (f == 0 || f == 1);
      }
      if (!ok) break;
      t_us.push_back(static_cast<uint32_t>(static_cast<uint64_t>(t) & 0xFFFFFFFFu));
      theta.push_back(th);
      omega.push_back(om);
      fresh.push_back(static_cast<uint8_t>(f));
      p = eol + 1;
    }
  }
  if (!ok) return py::none();
  auto as_array = [](const auto& v) {
    using T = typename std::decay_t<decltype(v)>::value_type;
    py::array_t<T> a(static_cast<py::ssize_t>(v.size()));
    if (!v.empty()) std::memcpy(a.mutable_data(), v.data(), v.size() * sizeof(T));
    return a;
  };
  return py::make_tuple(as_array(t_us), as_array(theta), as_array(omega), as_array(fresh));
}

// A run's tick CSV (host/run/read.py): per column 'f' (float) or 'i'
// (integer); an empty cell is "not reported". Returns [(values, present)]
// per column (f8 or i8, and u1), or None when a cell needs Python's parser.
// Floats: plain numbers, or repr's own "nan", "inf", "-inf".
py::object parse_columns(const py::bytes& data, const std::string& kinds) {
  const std::string_view text(PyBytes_AS_STRING(data.ptr()),
                              static_cast<size_t>(PyBytes_GET_SIZE(data.ptr())));
  const size_t ncols = kinds.size();
  if (ncols == 0) return py::none();
  std::vector<std::vector<double>> fcol(ncols);
  std::vector<std::vector<int64_t>> icol(ncols);
  std::vector<std::vector<uint8_t>> present(ncols);
  bool ok = true;
  {
    py::gil_scoped_release release;
    const size_t guess = text.size() / (ncols * 8) + 1;
    for (size_t k = 0; k < ncols; ++k) {
      if (kinds[k] == 'f') fcol[k].reserve(guess); else icol[k].reserve(guess);
      present[k].reserve(guess);
    }
    const char* p = text.data();
    const char* const end = p + text.size();
    while (ok && p < end) {
      const char* eol = static_cast<const char*>(std::memchr(p, '\n', static_cast<size_t>(end - p)));
      if (eol == nullptr) eol = end;
      const char* line_end = (eol > p && eol[-1] == '\r') ? eol - 1 : eol;
      if (line_end == p) {  // csv skips blank lines
        p = eol + 1;
        continue;
      }
      const char* b = p;
      for (size_t k = 0; k < ncols && ok; ++k) {
        const char* e = static_cast<const char*>(std::memchr(b, ',', static_cast<size_t>(line_end - b)));
        if (e == nullptr) e = line_end;
        if ((k + 1 < ncols) != (e < line_end)) {
          ok = false;  // too few or too many fields
          break;
        }
        const bool has = e > b;
        present[k].push_back(has ? 1 : 0);
        if (kinds[k] == 'f') {
          double v = 0.0;
          const size_t len = static_cast<size_t>(e - b);
          if (!has) {
          } else if (len == 3 && std::memcmp(b, "nan", 3) == 0) {
            v = __builtin_nan("");
          } else if (len == 3 && std::memcmp(b, "inf", 3) == 0) {
            v = __builtin_inf();
          } else if (len == 4 && std::memcmp(b, "-inf", 4) == 0) {
            v = -__builtin_inf();
          } else {
            ok = parse_double(b, e, &v);
          }
          fcol[k].push_back(v);
        } else {
          int64_t v = 0;
          if (has) {
            const char* digits = (*b == '-') ? b + 1 : b;
            ok = digits < e;
            for (const char* q = digits; ok && q < e; ++q) ok = *q >= '0' && *q <= '9';
            if (ok) {
              const auto r = std::from_chars(b, e, v);
              ok = r.ec == std::errc() && r.ptr == e;
            }
          }
          icol[k].push_back(v);
        }
        b = e + 1;
      }
      p = eol + 1;
    }
  }
  if (!ok) return py::none();
  py::list out;
  for (size_t k = 0; k < ncols; ++k) {
    const size_t n = present[k].size();
    py::array_t<uint8_t> mask(static_cast<py::ssize_t>(n));
    if (n) std::memcpy(mask.mutable_data(), present[k].data(), n);
    if (kinds[k] == 'f') {
      py::array_t<double> v(static_cast<py::ssize_t>(n));
      if (n) std::memcpy(v.mutable_data(), fcol[k].data(), n * sizeof(double));
      out.append(py::make_tuple(v, mask));
    } else {
      py::array_t<int64_t> v(static_cast<py::ssize_t>(n));
      if (n) std::memcpy(v.mutable_data(), icol[k].data(), n * sizeof(int64_t));
      out.append(py::make_tuple(v, mask));
    }
  }
  return out;
}

}  // namespace

void bind_csv_text(py::module_& m) {
  m.def("parse_columns", &parse_columns, py::arg("data"), py::arg("kinds"),
        "a tick CSV's columns in bulk, or None when a cell needs Python's parser");
  m.def("parse_stream_rows", &parse_stream_rows, py::arg("data"), py::arg("ncols"),
        py::arg("t_col"), py::arg("theta_col"), py::arg("omega_col"), py::arg("fresh_col"),
        "stream rows in bulk, or None when a row needs Python's parser");
  m.def("format_rows", &format_rows, py::arg("columns"),
        "CSV lines of equal-length numeric columns; floats exactly as Python's repr");
}
