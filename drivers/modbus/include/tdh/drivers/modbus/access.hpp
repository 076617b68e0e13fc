#pragma once
// Who may talk to the Modbus TCP server: lists of IPv4 addresses and CIDR
// blocks ("10.20.0.5", "10.20.0.0/24"), as industrial devices keep a list of
// trusted hosts. A rig network has a laptop, an HMI and a historian beside
// the PLC; a stray write from any of them would move the robot's next grab,
// so writes are kept to the hosts listed at commissioning.
//
//   ClientList w = ClientList::parse({"127.0.0.1", "10.20.0.0/24"});   // throws std::invalid_argument
//   w.contains(ipv4_of("10.20.0.7"))  -> true
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace tdh::drivers::modbus {

// An address block: the addresses whose first `prefix` bits equal `network`'s.
struct AddressBlock {
  std::uint32_t network = 0;  // host byte order, host bits zero
  int prefix = 32;            // 0..32
  bool contains(std::uint32_t address) const;
  std::string to_string() const;  // "10.20.0.0/24", "127.0.0.1"
};

// "a.b.c.d" or "a.b.c.d/n". A block with host bits set ("10.20.0.5/24") is
// refused: it is almost always a typo for one host or for the network.
// std::invalid_argument says what is wrong.
AddressBlock parse_address_block(const std::string& text);

// An IPv4 address in dotted quad, host byte order; nullopt if it is not one.
std::optional<std::uint32_t> parse_ipv4(const std::string& text);
std::string ipv4_to_string(std::uint32_t address);

class ClientList {
 public:
  static ClientList parse(const std::vector<std::string>& entries);  // throws std::invalid_argument
  bool contains(std::uint32_t address) const;
  bool empty() const { return blocks_.empty(); }
  const std::vector<AddressBlock>& blocks() const { return blocks_; }
  std::string to_string() const;  // "127.0.0.1, 10.20.0.0/24" (or "nobody")

 private:
  std::vector<AddressBlock> blocks_;
};

// What one connection may do, decided once when it is accepted.
struct ClientRights {
  bool read = true;
  bool write = true;
};

// The server's policy. read_clients: who may read (absent: every client);
// write_clients: who may write (absent: every client that may read). A list
// that is present, even empty, lets in only the addresses it holds. A client
// that may write may also read (a PLC reads its results); a client that may
// do neither is refused when it connects.
struct AccessPolicy {
  std::optional<ClientList> write_clients;
  std::optional<ClientList> read_clients;
  ClientRights rights_of(std::uint32_t address) const;
};

}  // namespace tdh::drivers::modbus
