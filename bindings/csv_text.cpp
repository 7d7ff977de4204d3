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
#include <vector>

namespace py = pybind11;

namespace {

// Append repr(x) to out.
void append_repr(std::string& out, double x) {
  if (x != x) {
    out += "nan";
    return;
  }
  if (x == __builtin_inf()) {
    out += "inf";
    return;
  }
  if (x == -__builtin_inf()) {
    out += "-inf";
    return;
  }
  char buf[40];
  const auto res = std::to_chars(buf, buf + sizeof buf, x, std::chars_format::scientific);
  const char* p = buf;
  const char* end = res.ptr;
  if (*p == '-') {
    out += '-';
    ++p;
  }
  // Mantissa digits (skip the point) up to 'e', then the exponent.
  char digits[24];
  int n = 0;
  for (; p < end && *p != 'e'; ++p) {
    if (*p != '.') digits[n++] = *p;
  }
  int exponent = 0;
  std::from_chars(p + 1 + (p[1] == '+' ? 1 : 0), end, exponent);
  const int decpt = exponent + 1;
  if (decpt <= -4 || decpt > 16) {
    out += digits[0];
    if (n > 1) {
      out += '.';
      out.append(digits + 1, n - 1);
    }
    out += 'e';
    out += exponent < 0 ? '-' : '+';
    const int e = exponent < 0 ? -exponent : exponent;
    if (e < 10) out += '0';
    out += std::to_string(e);
  } else if (decpt <= 0) {
    out += "0.";
    out.append(static_cast<size_t>(-decpt), '0');
    out.append(digits, n);
  } else if (decpt < n) {
    out.append(digits, decpt);
    out += '.';
    out.append(digits + decpt, n - decpt);
  } else {
    out.append(digits, n);
    out.append(static_cast<size_t>(decpt - n), '0');
    out += ".0";
  }
}

template <typename T>
void append_int(std::string& out, T v) {
  char buf[24];
  const auto res = std::to_chars(buf, buf + sizeof buf, v);
  out.append(buf, res.ptr);
}

enum Kind { kF8, kI1, kU1, kU4, kI8 };

struct Column {
  Kind kind;
  const void* data;
};

Column column_of(const py::array& a, py::ssize_t n) {
  if (a.ndim() != 1 || a.shape(0) != n) throw std::invalid_argument("columns must be 1-D, equal length");
  if (!(a.flags() & py::array::c_style)) throw std::invalid_argument("columns must be contiguous");
  const char code = a.dtype().kind();
  const py::ssize_t size = a.itemsize();
  if (code == 'f' && size == 8) return {kF8, a.data()};
  if (code == 'i' && size == 1) return {kI1, a.data()};
  if (code == 'u' && size == 1) return {kU1, a.data()};
  if (code == 'u' && size == 4) return {kU4, a.data()};
  if (code == 'i' && size == 8) return {kI8, a.data()};
  if (code == 'b' && size == 1) return {kU1, a.data()};
  throw std::invalid_argument("unsupported column dtype (f8, i1, u1, u4, i8, bool)");
}

// Rows of the columns as CSV lines ("\n" after each), as bytes.
py::bytes format_rows(const std::vector<py::array>& arrays) {
  if (arrays.empty()) return py::bytes("");
  const py::ssize_t n = arrays[0].ndim() == 1 ? arrays[0].shape(0) : -1;
  std::vector<Column> cols;
  cols.reserve(arrays.size());
  for (const auto& a : arrays) cols.push_back(column_of(a, n));
  std::string out;
  {
    py::gil_scoped_release release;
    out.reserve(static_cast<size_t>(n) * cols.size() * 12);
    for (py::ssize_t i = 0; i < n; ++i) {
      for (size_t k = 0; k < cols.size(); ++k) {
        if (k) out += ',';
        const Column& c = cols[k];
        switch (c.kind) {
          case kF8: append_repr(out, static_cast<const double*>(c.data)[i]); break;
          case kI1: append_int(out, static_cast<int>(static_cast<const int8_t*>(c.data)[i])); break;
          case kU1: append_int(out, static_cast<unsigned>(static_cast<const uint8_t*>(c.data)[i])); break;
          case kU4: append_int(out, static_cast<const uint32_t*>(c.data)[i]); break;
          case kI8: append_int(out, static_cast<const int64_t*>(c.data)[i]); break;
        }
      }
      out += '\n';
    }
  }
  return py::bytes(out);
}

}  // namespace

void bind_csv_text(py::module_& m) {
  m.def("format_rows", &format_rows, py::arg("columns"),
        "CSV lines of equal-length numeric columns; floats exactly as Python's repr");
}
