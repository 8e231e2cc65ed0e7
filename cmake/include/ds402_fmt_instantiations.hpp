// Force-included into every translation unit of ours that links fmt (see
// ds402_fmt_instantiations() in cmake/Ds402Targets.cmake); not part of the API.
//
// fmt 9 defines its formatting engine, detail::vformat_to<char>, as a template
// in <fmt/format.h> without an explicit instantiation declaration, so every
// file that logs a message through spdlog or calls fmt::format_to compiles the
// whole engine again: about 3.5 s of the 6 s a small file of canopen/ takes at
// -O2 -g. libfmt.so already holds that instantiation (format.cc); declaring it
// extern here makes each file use it. fmt 10 declares it itself.
//
// GCC only: libfmt.so is built by GCC, and clang mangles the dependent
// std::is_same in the template's signature differently (`sr3std7is_same`
// against GCC's `srSt7is_same`), so a clang object would reference a symbol
// the library does not have (the fuzzers, built by clang, failed to link).
#pragma once

#include <fmt/format.h>

#if FMT_VERSION >= 90000 && FMT_VERSION < 100000 && !defined(FMT_HEADER_ONLY) && \
    defined(__GNUC__) && !defined(__clang__)
namespace fmt {
inline namespace v9 {
namespace detail {
extern template FMT_API void vformat_to<char>(buffer<char>&, basic_string_view<char>,
                                              basic_format_args<buffer_context<char>>, locale_ref);
}  // namespace detail
}  // namespace v9
}  // namespace fmt
#endif
